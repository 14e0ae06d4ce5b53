//! A path tracer's frame drawn by simrig's renderer: the `scene/{i}.json` that
//! `scripts/pathtrace_reference.py` writes beside each Blender Cycles image (its lights, world,
//! floor, boxes and the part's material) turned into simrig's objects and [`SceneSetup`], so
//! that the two renderers can be compared at the same pose in the same scene — the calibration
//! test (tests/calibration.rs) and `simrig gap`'s side-by-side images.
//!
//! Units: Cycles' area light of power P watts radiates P / (π A) from its area A, so a light
//! aimed at the part from distance d gives it an irradiance P / (π d²) — simrig's directional
//! light colour. The world's colour × strength is a uniform radiance: simrig's sky. The floor
//! as the metal sees it is a Lambertian surface under both: albedo × (sky + Σ E cos θ / π).

use super::objects::{Light, Material, Pattern, RenderObject, SceneSetup, ToneCurve};
use crate::assets::TriMeshData;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::Deserialize;

/// One path-traced frame's scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceScene {
    /// Which renderer drew it (e.g. `Blender Cycles 5.0.1`).
    pub renderer: String,
    /// Samples per pixel.
    pub samples: u32,
    /// Blender's view transform: `AgX` or `Standard`.
    pub view: String,
    /// Exposure (EV).
    pub exposure: f64,
    /// The part's material.
    pub part: ReferenceMaterial,
    /// The uniform world.
    pub world: World,
    /// Area lights aimed at the part.
    pub lights: Vec<AreaLight>,
    /// The floor under the part.
    pub floor: Floor,
    /// Boxes on the floor.
    pub boxes: Vec<ReferenceBox>,
}

/// A Principled BSDF's base colour (linear), metallic and roughness.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceMaterial {
    /// Linear base colour.
    pub base_color: [f32; 3],
    /// 0 dielectric, 1 metal.
    pub metallic: f32,
    /// Roughness.
    pub roughness: f32,
}

/// The world's uniform background.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Linear colour.
    pub color: [f32; 3],
    /// Strength.
    pub strength: f32,
}

/// A square area light pointed at the world origin.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AreaLight {
    /// Always `area`.
    pub kind: String,
    /// World position (m).
    pub location: [f64; 3],
    /// Power (W).
    pub energy: f64,
    /// Side (m).
    pub size: f64,
}

/// The floor's material.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Floor {
    /// One colour.
    Plain {
        /// Linear albedo.
        color: [f32; 3],
        /// Roughness.
        roughness: f32,
    },
    /// Wood grain between two colours.
    Wood {
        /// The dark grain (linear).
        dark: [f32; 3],
        /// The light wood (linear).
        light: [f32; 3],
        /// Roughness.
        roughness: f32,
        /// The wave texture's scale.
        scale: f32,
        /// The wave texture's distortion.
        distortion: f32,
    },
}

impl Floor {
    /// The floor as simrig draws it: a plain colour, or its plank grain over the light wood
    /// (darkened to 0.4 × in the grain, about the dark wood's share), with as many bands a
    /// metre as Blender's wave texture draws on the 2 m floor (20 × scale / 2π per unit of its
    /// generated coordinates).
    pub fn material(&self) -> Material {
        match *self {
            Floor::Plain { color, roughness } => Material::plastic(color, roughness),
            Floor::Wood {
                light,
                roughness,
                scale,
                ..
            } => Material {
                pattern: Pattern::Grain,
                pattern_scale: 20.0 * scale / std::f32::consts::TAU / 2.0,
                ..Material::plastic(light, roughness)
            },
        }
    }

    /// Its mean albedo.
    pub fn albedo(&self) -> [f32; 3] {
        match *self {
            Floor::Plain { color, .. } => color,
            Floor::Wood { dark, light, .. } => std::array::from_fn(|k| 0.5 * (dark[k] + light[k])),
        }
    }
}

/// A box standing on the floor.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceBox {
    /// Full size (m).
    pub size: [f64; 3],
    /// Centre (world, m).
    pub centre: [f64; 3],
    /// Linear albedo.
    pub color: [f32; 3],
    /// Roughness.
    pub roughness: f32,
}

/// What a reference scene needs from the renderer: meshes to upload (the floor and each box)
/// and the objects that draw them.
pub struct DrawnScene {
    /// `(mesh, world_from_object, material, id)` for the floor and the boxes; the part is id 1.
    pub extras: Vec<(TriMeshData, Isometry3<f64>, Material, u32)>,
    /// The part's material.
    pub part: Material,
    /// Lights, sky, floor radiance, tone curve and exposure.
    pub setup: SceneSetup,
}

impl ReferenceScene {
    /// Reads and checks a `scene/{i}.json`.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let scene: Self =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if scene.lights.iter().any(|l| l.kind != "area") {
            return Err(format!("{}: only area lights are drawn", path.display()));
        }
        if !matches!(scene.view.as_str(), "AgX" | "Standard") {
            return Err(format!(
                "{}: view {:?}: expected AgX or Standard",
                path.display(),
                scene.view
            ));
        }
        Ok(scene)
    }

    /// The irradiance each light gives the part at `target` (W/m², Cycles' units), with its
    /// direction: P / (π d²) for a light aimed at it.
    pub fn light_irradiance(&self, target: &Point3<f64>) -> Vec<(Vector3<f64>, f64)> {
        self.lights
            .iter()
            .map(|l| {
                let to = Point3::from(l.location) - target;
                let d2 = to.norm_squared().max(1e-6);
                (to.normalize(), l.energy / (std::f64::consts::PI * d2))
            })
            .collect()
    }

    /// The scene as simrig draws it, the part at the world origin with bounding `sphere`
    /// (for its shadows).
    pub fn draw(&self, sphere: (Point3<f64>, f64)) -> DrawnScene {
        // The lights by the irradiance they give the part, the key light (the shadow caster)
        // first.
        let irradiance = self.light_irradiance(&sphere.0);
        let mut order: Vec<usize> = (0..self.lights.len()).collect();
        order.sort_by(|&a, &b| irradiance[b].1.total_cmp(&irradiance[a].1));
        let w = &self.world;
        let mut setup = SceneSetup {
            lights: (order.iter())
                .map(|&k| Light {
                    direction: irradiance[k].0,
                    color: [irradiance[k].1 as f32; 3],
                })
                .collect(),
            environment: 0.0,
            sky: w.color.map(|c| c * w.strength),
            tone: if self.view == "AgX" {
                ToneCurve::Agx
            } else {
                ToneCurve::Clip
            },
            exposure: 2f32.powf(self.exposure as f32),
            ..SceneSetup::default()
        };
        setup.ground = Some(setup.floor_radiance(self.floor.albedo()));
        setup.shadows_around(&Isometry3::identity(), sphere, 1);
        // The key light's penumbra at the floor beside the part's top: half the light's side ×
        // the part's height over the light's distance.
        if let (Some(f), Some(&k)) = (setup.shadow.as_mut(), order.first()) {
            let key = &self.lights[k];
            let top = 2.0 * sphere.0.z.max(sphere.1 * 0.5);
            f.softness = 0.5 * key.size * top / (Point3::from(key.location) - sphere.0).norm();
        }
        let mut extras = vec![(
            TriMeshData::cuboid([1.0, 1.0, 0.005]),
            Isometry3::translation(0.0, 0.0, -0.005),
            self.floor.material(),
            2,
        )];
        for (k, b) in self.boxes.iter().enumerate() {
            extras.push((
                TriMeshData::cuboid(b.size.map(|s| 0.5 * s)),
                Isometry3::translation(b.centre[0], b.centre[1], b.centre[2]),
                Material::plastic(b.color, b.roughness),
                3 + k as u32,
            ));
        }
        let p = &self.part;
        DrawnScene {
            extras,
            part: Material {
                metallic: p.metallic,
                roughness: p.roughness,
                ..Material::plastic(p.base_color, p.roughness)
            },
            setup,
        }
    }
}

/// Uploads a drawn scene's meshes and returns the objects to render (the part, mesh
/// `part_mesh`, first).
pub fn objects(
    renderer: &mut super::Renderer,
    part_mesh: usize,
    drawn: &DrawnScene,
) -> Vec<RenderObject> {
    let mut out = vec![RenderObject {
        mesh: part_mesh,
        pose: Isometry3::identity(),
        material: drawn.part,
        id: 1,
    }];
    for (mesh, pose, material, id) in &drawn.extras {
        out.push(RenderObject {
            mesh: renderer.add_mesh(mesh),
            pose: *pose,
            material: *material,
            id: *id,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_loads_and_bad_ones_are_one_line_naming_the_file() {
        let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/golden/cycles_table/scene/0.json");
        let scene = ReferenceScene::load(&golden).expect("the stored scene");
        assert_eq!(scene.lights.len(), 2);
        assert!(matches!(scene.floor, Floor::Wood { .. }));
        let text = std::fs::read_to_string(&golden).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let bad = tmp.path().join("0.json");
        for (text, want) in [
            (
                text.replace("\"AgX\"", "\"Filmic\""),
                "view \"Filmic\": expected AgX or Standard",
            ),
            (
                text.replace("\"area\"", "\"spot\""),
                "only area lights are drawn",
            ),
            (
                text.replace("\"strength\"", "\"strenght\""),
                "unknown field `strenght`",
            ),
            (text[..text.len() / 2].to_string(), "EOF while parsing"),
        ] {
            std::fs::write(&bad, text).unwrap();
            let err = ReferenceScene::load(&bad).unwrap_err();
            assert!(err.starts_with(&bad.display().to_string()), "{err}");
            assert!(err.contains(want), "{err}");
            assert_eq!(err.lines().count(), 1, "{err}");
        }
    }
}
