//! What each dataset frame shows: the camera on its shell, the part's material varied about its
//! own, lights, exposure, sensor noise and blur, and (on the table background) the table and
//! distractors. Every choice is drawn from the frame's own seeded stream, so frame i is the
//! same whichever renderer draws it and however many there are.

use crate::assets::PartModel;
use crate::camera::{Frame, Light, Material, Pattern, RenderObject, SceneSetup};
use crate::dataset::sampling::{ShellSampler, canonical_label};
use crate::math::stage_rng;
use crate::scenario::{DatasetBackground, DatasetConfig};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::sync::Arc;

/// A renderer's mesh indices.
pub struct SceneMeshes {
    /// The part.
    pub part: usize,
    /// The table top.
    pub table: usize,
    /// Two distractor boxes.
    pub distractors: [usize; 2],
}

/// What a frame needs besides its pixels, decided when it is submitted.
pub struct Meta {
    /// The frame's index.
    pub index: usize,
    /// `camera_from_part`, canonical about the part's symmetry.
    pub label: Isometry3<f64>,
    /// The sensor noise's seed.
    pub noise_seed: u64,
    /// Sensor noise (8-bit levels).
    pub noise: f64,
    /// Lens blur (px).
    pub blur: f64,
    /// The background image, if any.
    pub background: Option<Arc<Vec<u8>>>,
    /// The part rendered alone (BOP with distractors).
    pub alone: Option<Frame>,
}

/// The inputs every frame is drawn from.
pub struct ScenePlan<'a> {
    /// The scenario's seed.
    pub seed: u64,
    /// Camera poses on a shell around the part.
    pub sampler: &'a ShellSampler,
    /// The point the camera looks at (part frame).
    pub centre: Point3<f64>,
    /// The part.
    pub part: &'a PartModel,
    /// Its bounding sphere (part frame), for its shadows.
    pub part_sphere: (Point3<f64>, f64),
    /// The dataset settings.
    pub cfg: &'a DatasetConfig,
    /// Background images (may be empty).
    pub backgrounds: &'a [Arc<Vec<u8>>],
}

impl ScenePlan<'_> {
    /// The domain randomisation of a frame, around the part's own material: roughness and
    /// tint, one to three lights, the environment's strength and turn, exposure, sensor noise
    /// and lens blur (the noise and blur are returned).
    fn randomise(
        &self,
        rng: &mut impl Rng,
        surface: &mut Material,
        setup: &mut SceneSetup,
    ) -> (f64, f64) {
        let [r0, r1] = self.part.material.roughness_range;
        surface.roughness = rng.random_range(r0..r1);
        let tint: f32 = rng.random_range(0.95..1.05);
        surface.base_color = surface.base_color.map(|c| (c * tint).min(1.0));
        let lights = rng.random_range(1..=3);
        setup.lights = (0..lights)
            .map(|_| {
                let (az, el) = (
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(0.3..1.5_f64),
                );
                let warm: f32 = rng.random_range(-0.1..0.1);
                let intensity: f32 = rng.random_range(1.0..3.5);
                Light {
                    direction: Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
                    color: [
                        intensity * (1.0 + warm),
                        intensity,
                        intensity * (1.0 - warm),
                    ],
                }
            })
            .collect();
        setup.environment = rng.random_range(0.6..1.4);
        setup.environment_yaw = rng.random_range(0.0..std::f32::consts::TAU);
        setup.exposure = rng.random_range(0.8..1.2);
        let noise = rng.random_range(0.0..3.0);
        let (b0, b1) = (self.cfg.blur_px[0].get(), self.cfg.blur_px[1].get());
        let blur = if b1 > b0 {
            rng.random_range(b0..b1)
        } else {
            b0
        };
        (noise, blur)
    }

    /// Frame `i`: `world_from_camera`, the objects, the lights and what the encoder needs.
    pub fn frame(
        &self,
        i: usize,
        meshes: &SceneMeshes,
    ) -> (Isometry3<f64>, Vec<RenderObject>, SceneSetup, Meta) {
        let mut rng = stage_rng(self.seed, "dataset", i as u64);
        let world_from_camera = self.sampler.sample(&mut rng, &self.centre);
        // The part's own material (brass for the reference bushing), varied about its values.
        let mut surface = self.part.material.render();
        let mut setup = SceneSetup::default();
        let (noise, blur) = if self.cfg.randomize {
            self.randomise(&mut rng, &mut surface, &mut setup)
        } else {
            (0.0, 0.0)
        };
        setup.shadows_around(&Isometry3::identity(), self.part_sphere, 1);
        let mut objects = vec![RenderObject {
            mesh: meshes.part,
            pose: Isometry3::identity(),
            material: surface,
            id: 1,
        }];
        if self.cfg.background == DatasetBackground::Table {
            table_scene(&mut rng, meshes, &mut objects);
        }
        let label = canonical_label(&world_from_camera.inverse(), &self.part.symmetry);
        let background = (!self.backgrounds.is_empty())
            .then(|| self.backgrounds[rng.random_range(0..self.backgrounds.len())].clone());
        let meta = Meta {
            index: i,
            label,
            noise_seed: rng.random(),
            noise,
            blur,
            background,
            alone: None,
        };
        (world_from_camera, objects, setup, meta)
    }
}

/// A textured table under the part and up to three distractor boxes beside it.
fn table_scene(rng: &mut impl Rng, meshes: &SceneMeshes, objects: &mut Vec<RenderObject>) {
    let mut table = Material::plastic(
        [
            rng.random_range(0.3..0.9),
            rng.random_range(0.3..0.9),
            rng.random_range(0.3..0.9),
        ],
        rng.random_range(0.4..0.9),
    );
    // Drawn as u32, as ever: the same stream gives the same datasets.
    table.pattern = Pattern::ALL[rng.random_range(0..4u32) as usize];
    table.pattern_scale = rng.random_range(10.0..60.0);
    objects.push(RenderObject {
        mesh: meshes.table,
        pose: Isometry3::translation(0.0, 0.0, -0.005),
        material: table,
        id: 2,
    });
    for d in 0..rng.random_range(0..4) {
        let (r, a) = (
            rng.random_range(0.03..0.08),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let pose = Isometry3::from_parts(
            Translation3::new(r * a.cos(), r * a.sin(), 0.01),
            // Distractor yaw in [0, 3.14): not PI, so that seeded datasets stay the same.
            #[allow(clippy::approx_constant)]
            UnitQuaternion::from_euler_angles(0.0, 0.0, rng.random_range(0.0..3.14)),
        );
        let m = Material::plastic(
            [
                rng.random_range(0.1..0.9),
                rng.random_range(0.1..0.9),
                rng.random_range(0.1..0.9),
            ],
            rng.random_range(0.3..0.8),
        );
        objects.push(RenderObject {
            mesh: meshes.distractors[d % 2],
            pose,
            material: m,
            id: 3 + d as u32,
        });
    }
}
