//! What the renderer draws and what it hands back: materials (metallic-roughness with an
//! optional procedural pattern), lights, objects, the scene setup, and the rendered frame.

use nalgebra::{Isometry3, Vector3};

/// A procedural albedo pattern (the shader's `pattern` uniform is its index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pattern {
    /// The base colour alone.
    #[default]
    Plain,
    /// A checkerboard.
    Checker,
    /// Value noise.
    Noise,
    /// Wood: a veneer's growth rings.
    Wood,
    /// Wood: a plank's grain, meandering bands.
    Grain,
}

impl Pattern {
    /// The patterns in the shader's order.
    pub const ALL: [Pattern; 5] = [
        Self::Plain,
        Self::Checker,
        Self::Noise,
        Self::Wood,
        Self::Grain,
    ];

    /// The shader's index of the pattern.
    pub fn index(self) -> u32 {
        self as u32
    }

    /// The pattern's mean over its base colour.
    pub fn mean(self) -> f32 {
        match self {
            Self::Plain => 1.0,
            Self::Checker => 0.775,
            Self::Noise => 0.75,
            Self::Wood => 0.72,
            Self::Grain => 0.7,
        }
    }
}

/// A metallic-roughness material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Linear base colour.
    pub base_color: [f32; 3],
    /// 0 dielectric, 1 metal.
    pub metallic: f32,
    /// Perceptual roughness in [0.04, 1].
    pub roughness: f32,
    /// Albedo pattern.
    pub pattern: Pattern,
    /// Pattern frequency (per metre).
    pub pattern_scale: f32,
}

impl Material {
    /// Polished brass (CuZn): linear F0 ≈ (0.91, 0.78, 0.42), metallic, roughness 0.3.
    pub fn brass() -> Self {
        Self {
            base_color: [0.91, 0.78, 0.42],
            metallic: 1.0,
            roughness: 0.3,
            pattern: Pattern::Plain,
            pattern_scale: 1.0,
        }
    }

    /// A plain dielectric.
    pub fn plastic(color: [f32; 3], roughness: f32) -> Self {
        Self {
            base_color: color,
            metallic: 0.0,
            roughness,
            pattern: Pattern::Plain,
            pattern_scale: 1.0,
        }
    }
}

/// A light: direction towards it (world frame) and colour × intensity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit direction from the scene towards the light, world frame.
    pub direction: Vector3<f64>,
    /// Linear RGB radiance scale.
    pub color: [f32; 3],
}

/// What is behind everything.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// A plain colour (white: the paper's case).
    Color([f32; 3]),
}

/// An object to draw.
#[derive(Debug, Clone, Copy)]
pub struct RenderObject {
    /// Mesh index from [`Renderer::add_mesh`].
    pub mesh: usize,
    /// `world_from_object`.
    pub pose: Isometry3<f64>,
    /// Material.
    pub material: Material,
    /// Instance id written to the id target (0 is the background).
    pub id: u32,
}

/// The camera's tone curve: how scene radiance × exposure becomes a display value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ToneCurve {
    /// ACES filmic (Narkowicz's fit): contrasty, saturated highlights.
    #[default]
    Aces,
    /// AgX (Sobotka's, as Blender's default view; Wrensch's polynomial fit): gentle, highlights
    /// desaturate towards white as a film's or a phone's do.
    Agx,
    /// Plain sRGB, clipped at 1: a machine-vision camera without a curve.
    Clip,
}

impl ToneCurve {
    /// The curves, in the shader's order.
    pub const ALL: [ToneCurve; 3] = [Self::Aces, Self::Agx, Self::Clip];

    /// The shader's index of the curve (its `TONE` constant).
    pub fn index(self) -> f32 {
        self as u32 as f32
    }
}

/// Lights, environment and exposure of a frame.
#[derive(Debug, Clone)]
pub struct SceneSetup {
    /// Up to four lights.
    pub lights: Vec<Light>,
    /// The studio environment's intensity (above the horizon).
    pub environment: f32,
    /// A uniform sky added above the horizon (linear radiance; zero: the studio alone).
    pub sky: [f32; 3],
    /// What the floor sends from below the horizon (linear radiance): the floor as lit, seen in
    /// the metal and lighting what faces down; none: the studio's own floor × `environment`.
    pub ground: Option<[f32; 3]>,
    /// The camera's tone curve.
    pub tone: ToneCurve,
    /// Environment rotation about world z (rad).
    pub environment_yaw: f32,
    /// Exposure multiplier before tone mapping.
    pub exposure: f32,
    /// Background.
    pub background: Background,
    /// Where the key light (the first) casts shadows: none draws no shadow.
    pub shadow: Option<ShadowFocus>,
    /// The part as a sphere (world centre, radius in m) that shades what is near it from the
    /// environment's light — the contact shadow on the floor beneath and beside it — as a
    /// sphere's analytic ambient occlusion; the object with this id is the part itself, which
    /// it does not shade (none: no such term).
    pub occluder: Option<Occluder>,
}

/// The region the key light's shadow map covers: a sphere in the world frame around what
/// casts and receives the shadows that matter (the part and the floor beside it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowFocus {
    /// Centre (world, m).
    pub centre: nalgebra::Point3<f64>,
    /// Radius (m): the map's texels are 2·radius / 1024 wide.
    pub radius: f64,
    /// The penumbra's half-width (m): a light's size × the occluder's height over its
    /// distance; at least the map's filter (one texel).
    pub softness: f64,
}

/// The default penumbra half-width (m): a soft box a few metres off.
pub const SHADOW_SOFTNESS: f64 = 0.001;

impl Default for SceneSetup {
    fn default() -> Self {
        Self {
            lights: vec![Light {
                direction: Vector3::new(0.3, -0.4, 1.0).normalize(),
                color: [2.5, 2.4, 2.3],
            }],
            environment: 1.0,
            sky: [0.0; 3],
            ground: None,
            tone: ToneCurve::Aces,
            environment_yaw: 0.0,
            exposure: 1.0,
            background: Background::Color([1.0, 1.0, 1.0]),
            shadow: None,
            occluder: None,
        }
    }
}

/// A sphere standing for a part, for the contact shadow it casts on what is near it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    /// Centre (world, m).
    pub centre: nalgebra::Point3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// The part's object id (it does not shade itself).
    pub id: u32,
}

/// How far the key light's shadow map reaches around the part (m): the floor and the
/// distractors beside it.
pub const SHADOW_REACH: f64 = 0.12;

impl SceneSetup {
    /// What a lit floor of mean `albedo` sends up (linear radiance): a Lambertian surface under
    /// the lights, the sky and the studio (its irradiance on an upward face over π is about
    /// 0.9 × its intensity) — what a metal standing on it mirrors below the horizon
    /// ([`SceneSetup::ground`]).
    pub fn floor_radiance(&self, albedo: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|k| {
            let direct: f32 = (self.lights.iter())
                .map(|l| l.color[k] * l.direction.normalize().z.max(0.0) as f32)
                .sum();
            albedo[k] * (self.sky[k] + 0.9 * self.environment + direct / std::f32::consts::PI)
        })
    }

    /// Shadows around the part (object `id`) at `world_from_part` with its bounding `sphere`
    /// (part frame, [`bounding_sphere`]): the key light's shadow map over [`SHADOW_REACH`]
    /// around it, and the sphere as the environment's occluder.
    pub fn shadows_around(
        &mut self,
        world_from_part: &Isometry3<f64>,
        (mid, radius): (nalgebra::Point3<f64>, f64),
        id: u32,
    ) {
        let centre = world_from_part * mid;
        self.shadow = Some(ShadowFocus {
            centre,
            radius: SHADOW_REACH,
            softness: SHADOW_SOFTNESS,
        });
        self.occluder = Some(Occluder { centre, radius, id });
    }
}

/// The sphere about a mesh's axis-aligned bounds (centre in the mesh frame, radius), the
/// part's occluder in [`SceneSetup::shadows_around`]: computed once per part, not per frame.
pub fn bounding_sphere(mesh: &crate::assets::TriMeshData) -> (nalgebra::Point3<f64>, f64) {
    let (lo, hi) = mesh.bounds();
    let mid = nalgebra::Point3::from(std::array::from_fn::<f64, 3, _>(|k| 0.5 * (lo[k] + hi[k])));
    let radius = 0.5 * (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    (mid, radius)
}

/// A rendered frame read back from the GPU.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// RGB8, row-major, sRGB encoded.
    pub rgb: Vec<u8>,
    /// Instance id per pixel (0: background).
    pub ids: Vec<u32>,
}

impl Frame {
    /// A binary mask (255 where the pixel shows instance `id`).
    pub fn mask(&self, id: u32) -> Vec<u8> {
        let mut out = Vec::new();
        self.mask_into(id, &mut out);
        out
    }

    /// As [`Frame::mask`], into a reused buffer.
    pub fn mask_into(&self, id: u32, out: &mut Vec<u8>) {
        out.clear();
        out.extend(self.ids.iter().map(|&i| if i == id { 255 } else { 0 }));
    }
}
