//! What each dataset frame shows: the camera on its shell, the part's material varied about its
//! own, lights, exposure, sensor noise and blur, and (on the table background) the table and
//! distractors. Every choice is drawn from the frame's own seeded stream, so frame i is the
//! same whichever renderer draws it and however many there are.

use crate::assets::PartModel;
use crate::camera::{Frame, Light, Material, Pattern, RenderObject, SceneSetup, ToneCurve};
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
    /// The domain randomisation of a frame, around the part's own material: roughness, tint
    /// and brightness; one to three lights over a wide range of irradiance and softness; the
    /// studio's strength (none: a plain room) and turn, a uniform sky; the camera's tone curve
    /// and exposure; sensor noise and lens blur (the noise and blur are returned). Calibrated
    /// against Blender Cycles (tests/calibration.rs): its frames lie inside these ranges.
    fn randomise(
        &self,
        rng: &mut impl Rng,
        surface: &mut Material,
        setup: &mut SceneSetup,
    ) -> (f64, f64) {
        let [r0, r1] = self.part.material.roughness_range;
        surface.roughness = rng.random_range((r0 - 0.1).max(0.05)..r1 + 0.05);
        let bright: f32 = rng.random_range(0.85..1.08);
        let tint: [f32; 3] = std::array::from_fn(|_| rng.random_range(0.94..1.06));
        surface.base_color =
            std::array::from_fn(|k| (surface.base_color[k] * tint[k] * bright).min(1.0));
        let lights = rng.random_range(1..=3);
        let log_uniform = |rng: &mut dyn rand::RngCore, lo: f32, hi: f32| {
            (rng.random_range(lo.ln()..hi.ln())).exp()
        };
        setup.lights = (0..lights)
            .map(|_| {
                let (az, el) = (
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(0.3..1.5_f64),
                );
                let warm: f32 = rng.random_range(-0.1..0.1);
                let intensity = log_uniform(rng, 1.0, 16.0);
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
        setup.environment = if rng.random_bool(0.4) {
            0.0
        } else {
            rng.random_range(0.4..1.4)
        };
        let sky = rng.random_range(0.05..0.6);
        let sky_warm: f32 = rng.random_range(-0.08..0.08);
        setup.sky = [sky * (1.0 + sky_warm), sky, sky * (1.0 - sky_warm)];
        setup.environment_yaw = rng.random_range(0.0..std::f32::consts::TAU);
        setup.tone = ToneCurve::ALL[rng.random_range(0..ToneCurve::ALL.len())];
        // An auto-exposing camera: what a white sheet on the floor would send (the lights,
        // the sky and the studio) brought to a level the curve keeps detail in — AgX's
        // shoulder holds a few times more than ACES's, and a plain clip less.
        let white = setup.floor_radiance([1.0; 3])[1].max(1e-3);
        let (lo, hi) = match setup.tone {
            ToneCurve::Agx => (0.6, 4.0),
            ToneCurve::Aces => (0.5, 2.0),
            ToneCurve::Clip => (0.4, 1.0),
        };
        setup.exposure = log_uniform(rng, lo, hi) / white;
        if let Some(shadow) = setup.shadow.as_mut() {
            shadow.softness = rng.random_range(0.0005..0.009);
        }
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
        setup.shadows_around(&Isometry3::identity(), self.part_sphere, 1);
        let (noise, blur) = if self.cfg.randomize {
            self.randomise(&mut rng, &mut surface, &mut setup)
        } else {
            (0.0, 0.0)
        };
        let mut objects = vec![RenderObject {
            mesh: meshes.part,
            pose: Isometry3::identity(),
            material: surface,
            id: 1,
        }];
        // What the metal mirrors below the horizon: the table, or the white sheet the part
        // stands on against the white background.
        let albedo = match self.cfg.background {
            DatasetBackground::Table => table_scene(&mut rng, meshes, &mut objects),
            DatasetBackground::White => [0.9; 3],
        };
        setup.ground = Some(setup.floor_radiance(albedo));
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

/// The table's material: a neutral plain surface (a white or grey bench), wood, or a painted
/// colour with a pattern — about a third each.
fn table_material(rng: &mut impl Rng) -> Material {
    let kind = rng.random_range(0..3u32);
    match kind {
        0 => {
            let grey = rng.random_range(0.45..0.92);
            let c: [f32; 3] = std::array::from_fn(|_| grey * rng.random_range(0.97..1.03));
            Material::plastic(c, rng.random_range(0.4..0.9))
        }
        1 => {
            // Wood: an orange-brown, light to dark (Cycles' reference draws the same family).
            let light: f32 = rng.random_range(0.22..0.6);
            let c = [light * 1.4, light, light * rng.random_range(0.4..0.65)].map(|v| v.min(0.95));
            Material {
                pattern: if rng.random_bool(0.5) {
                    Pattern::Wood
                } else {
                    Pattern::Grain
                },
                pattern_scale: rng.random_range(8.0..40.0),
                ..Material::plastic(c, rng.random_range(0.4..0.8))
            }
        }
        _ => {
            let mut m = Material::plastic(
                std::array::from_fn(|_| rng.random_range(0.3..0.9)),
                rng.random_range(0.4..0.9),
            );
            m.pattern = Pattern::ALL[rng.random_range(0..4u32) as usize];
            m.pattern_scale = rng.random_range(10.0..60.0);
            m
        }
    }
}

/// A textured table under the part and up to three distractor boxes beside it; returns the
/// table's mean albedo.
fn table_scene(
    rng: &mut impl Rng,
    meshes: &SceneMeshes,
    objects: &mut Vec<RenderObject>,
) -> [f32; 3] {
    let table = table_material(rng);
    let albedo = table.base_color.map(|c| c * table.pattern.mean());
    // Turned, so that a plank's grain runs any way.
    let yaw = rng.random_range(0.0..std::f64::consts::TAU);
    objects.push(RenderObject {
        mesh: meshes.table,
        pose: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -0.005),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        ),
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
    albedo
}
