//! The offscreen renderer: meshes, materials and lights in, colour + instance ids + depth out.

use super::context::{CameraError, GpuContext};
use super::intrinsics::Intrinsics;
use crate::assets::TriMeshData;
use bytemuck::{Pod, Zeroable};
use nalgebra::{Isometry3, Matrix4, Vector3};
use std::collections::HashMap;

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const MAX_OBJECTS: usize = 64;
const OBJECT_STRIDE: u64 = 256;
const NEAR: f64 = 0.01;
const FAR: f64 = 20.0;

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
    /// Wood grain.
    Wood,
}

impl Pattern {
    /// The patterns in the shader's order.
    pub const ALL: [Pattern; 4] = [Self::Plain, Self::Checker, Self::Noise, Self::Wood];

    /// The shader's index of the pattern.
    pub fn index(self) -> u32 {
        self as u32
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

/// Lights, environment and exposure of a frame.
#[derive(Debug, Clone)]
pub struct SceneSetup {
    /// Up to four lights.
    pub lights: Vec<Light>,
    /// Environment (reflection) intensity.
    pub environment: f32,
    /// Environment rotation about world z (rad).
    pub environment_yaw: f32,
    /// Exposure multiplier before tone mapping.
    pub exposure: f32,
    /// Background.
    pub background: Background,
}

impl Default for SceneSetup {
    fn default() -> Self {
        Self {
            lights: vec![Light {
                direction: Vector3::new(0.3, -0.4, 1.0).normalize(),
                color: [2.5, 2.4, 2.3],
            }],
            environment: 1.0,
            environment_yaw: 0.0,
            exposure: 1.0,
            background: Background::Color([1.0, 1.0, 1.0]),
        }
    }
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

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FrameUniform {
    proj: [[f32; 4]; 4],
    env_from_camera: [[f32; 4]; 4],
    light_dir: [[f32; 4]; 4],
    light_col: [[f32; 4]; 4],
    params: [f32; 4],
    sh: [[f32; 4]; 9],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ObjectUniform {
    camera_from_object: [[f32; 4]; 4],
    normal_mat: [[f32; 4]; 4],
    base_color: [f32; 4],
    mat: [f32; 4],
    id: [u32; 4],
    env: [f32; 4],
    _pad: [f32; 16],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    pos: [f32; 3],
    nrm: [f32; 3],
}

struct GpuMesh {
    /// Three vertices per triangle, unindexed.
    vertices: wgpu::Buffer,
    /// Closed and facing outward: its back faces are culled.
    closed: bool,
    /// Triangle centroids in the mesh frame, to draw nearer triangles first.
    centroids: Vec<[f32; 3]>,
}

/// Column-major f32 array of a matrix (WGSL layout).
fn cols(m: &Matrix4<f64>) -> [[f32; 4]; 4] {
    let mut out = [[0.0f32; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            out[c][r] = m[(r, c)] as f32;
        }
    }
    out
}

/// Per-corner normals of a triangle mesh: face normals averaged over the faces that share a
/// position and lie within 40° (smooth turned surfaces, sharp edges kept).
pub fn smooth_normals(mesh: &TriMeshData) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let key = |p: &nalgebra::Point3<f64>| {
        (
            (p.x * 1e6).round() as i64,
            (p.y * 1e6).round() as i64,
            (p.z * 1e6).round() as i64,
        )
    };
    let face_normals: Vec<Vector3<f64>> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            (b - a)
                .cross(&(c - a))
                .try_normalize(1e-18)
                .unwrap_or_else(Vector3::z)
        })
        .collect();
    let mut by_pos: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &i in t {
            by_pos
                .entry(key(&mesh.vertices[i as usize]))
                .or_default()
                .push(f);
        }
    }
    let cos_limit = 40f64.to_radians().cos();
    let mut pos = Vec::with_capacity(mesh.triangles.len() * 3);
    let mut nrm = Vec::with_capacity(mesh.triangles.len() * 3);
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &i in t {
            let p = mesh.vertices[i as usize];
            let mut n = Vector3::zeros();
            for &g in &by_pos[&key(&p)] {
                if face_normals[g].dot(&face_normals[f]) >= cos_limit {
                    n += face_normals[g];
                }
            }
            let n = n.try_normalize(1e-18).unwrap_or(face_normals[f]);
            pos.push([p.x as f32, p.y as f32, p.z as f32]);
            nrm.push([n.x as f32, n.y as f32, n.z as f32]);
        }
    }
    (pos, nrm)
}

/// A frame submitted to the GPU and not yet read back.
#[derive(Debug)]
pub struct PendingFrame {
    slot: usize,
    submission: wgpu::SubmissionIndex,
    /// [x, y, w, h] read back.
    region: [u32; 4],
    /// The sRGB8 background colour outside the region.
    background: [u8; 3],
}

/// Which variant of the shader and rasteriser state draws an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct PipelineKey {
    /// Cull back faces: the mesh is closed and outward-facing (open meshes are two-sided).
    cull: bool,
    /// The material has a procedural albedo pattern.
    patterned: bool,
    /// The material is a pure metal (metallic 1: no diffuse terms).
    metal: bool,
}

impl PipelineKey {
    fn new(closed: bool, m: &Material) -> Self {
        Self {
            cull: closed,
            patterned: m.pattern != Pattern::Plain,
            metal: m.metallic >= 1.0,
        }
    }
}

/// The renderer for one camera model.
pub struct Renderer {
    ctx: GpuContext,
    intrinsics: Intrinsics,
    shader: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    /// The pipelines, compiled when first needed, by [`PipelineKey`].
    pipelines: std::cell::RefCell<std::collections::HashMap<PipelineKey, wgpu::RenderPipeline>>,
    /// The frame's triangle order, every object's nearest triangles first (grown on demand).
    index_buf: std::cell::RefCell<wgpu::Buffer>,
    /// The environment's irradiance / π in spherical harmonics (the shader's `frame.sh`).
    irradiance_sh: [[f32; 4]; 9],
    frame_buf: wgpu::Buffer,
    object_buf: wgpu::Buffer,
    frame_bg: wgpu::BindGroup,
    object_bg: wgpu::BindGroup,
    color: wgpu::Texture,
    ids: wgpu::Texture,
    depth: wgpu::TextureView,
    /// Two frames in flight, each with a colour and an id readback buffer.
    readback: [[wgpu::Buffer; 2]; 2],
    next_slot: std::cell::Cell<usize>,
    meshes: Vec<GpuMesh>,
}

/// The two pre-filtered specular layers that bracket a roughness, and the blend between them.
fn specular_layers(roughness: f32) -> [f32; 4] {
    let levels = super::environment::ROUGHNESS_LEVELS;
    let r = roughness.clamp(levels[0], 1.0);
    let lo = (0..levels.len() - 1)
        .rev()
        .find(|&i| r >= levels[i])
        .unwrap_or(0);
    let hi = (lo + 1).min(levels.len() - 1);
    let t = ((r - levels[lo]) / (levels[hi] - levels[lo]).max(1e-4)).clamp(0.0, 1.0);
    [lo as f32, hi as f32, t, 0.0]
}

/// The buffer that holds a frame's triangle order.
fn index_buffer(device: &wgpu::Device, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("triangle order"),
        size,
        usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Sets `buf` to `count` copies of `pattern`, doubling the filled prefix (memcpy speed).
fn fill_repeating(buf: &mut Vec<u8>, pattern: &[u8], count: usize) {
    let len = pattern.len() * count;
    buf.clear();
    buf.resize(len, 0);
    if len == 0 {
        return;
    }
    buf[..pattern.len()].copy_from_slice(pattern);
    let mut filled = pattern.len();
    while filled < len {
        let n = filled.min(len - filled);
        buf.copy_within(..n, filled);
        filled += n;
    }
}

/// Bytes per row padded to wgpu's 256-byte copy alignment.
fn padded_row(width: u32, bytes_per_pixel: u32) -> u32 {
    let unpadded = width * bytes_per_pixel;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

impl Renderer {
    /// A renderer for images of the given intrinsics.
    pub fn new(ctx: GpuContext, intrinsics: Intrinsics) -> Result<Self, CameraError> {
        let limit = ctx.device.limits().max_texture_dimension_2d;
        if intrinsics.width > limit || intrinsics.height > limit {
            return Err(CameraError::Invalid(format!(
                "image {}x{} exceeds the adapter's {limit} px limit",
                intrinsics.width, intrinsics.height
            )));
        }
        let device = &ctx.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pbr"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let uniform_entry = |dynamic: bool| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[
                uniform_entry(false),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("object"),
            entries: &[uniform_entry(true)],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let index_buf = std::cell::RefCell::new(index_buffer(device, 4096));
        let frame_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let object_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: OBJECT_STRIDE * MAX_OBJECTS as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // The pre-filtered environment, uploaded once.
        let layers = super::environment::ROUGHNESS_LEVELS.len() as u32;
        let texels: Vec<half::f16> = super::environment::prefiltered_layers()
            .iter()
            .flat_map(|p| p.map(half::f16::from_f32))
            .collect();
        use wgpu::util::DeviceExt;
        let env_tex = device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some("environment"),
                size: wgpu::Extent3d {
                    width: super::environment::ENV_W as u32,
                    height: super::environment::ENV_H as u32,
                    depth_or_array_layers: layers,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba16Float,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            bytemuck::cast_slice(&texels),
        );
        let env_view = env_tex.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let env_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let frame_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &frame_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&env_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&env_sampler),
                },
            ],
        });
        let object_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &object_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &object_buf,
                    offset: 0,
                    size: std::num::NonZeroU64::new(std::mem::size_of::<ObjectUniform>() as u64),
                }),
            }],
        });
        let size = wgpu::Extent3d {
            width: intrinsics.width,
            height: intrinsics.height,
            depth_or_array_layers: 1,
        };
        let target = |format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = target(
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let ids = target(
            ID_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&Default::default());
        let rb_size = (padded_row(intrinsics.width, 4) * intrinsics.height) as u64;
        let buffer = || {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: rb_size,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let readback = [[buffer(), buffer()], [buffer(), buffer()]];
        let irradiance_sh = super::environment::irradiance_sh().map(|c| [c[0], c[1], c[2], 0.0]);
        Ok(Self {
            ctx,
            intrinsics,
            shader,
            layout,
            pipelines: Default::default(),
            index_buf,
            irradiance_sh,
            frame_buf,
            object_buf,
            frame_bg,
            object_bg,
            color,
            ids,
            depth,
            readback,
            next_slot: std::cell::Cell::new(0),
            meshes: Vec::new(),
        })
    }

    /// The adapter name.
    pub fn adapter_name(&self) -> &str {
        &self.ctx.adapter_name
    }

    /// Whether it renders on the CPU (a software rasteriser).
    pub fn software(&self) -> bool {
        self.ctx.software
    }

    /// The camera model.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The pipeline for `key`, compiled on first use (a software rasteriser compiles each
    /// variant in tens of milliseconds, and most scenes need one or two of the eight).
    fn pipeline(&self, key: PipelineKey) -> wgpu::RenderPipeline {
        self.pipelines
            .borrow_mut()
            .entry(key)
            .or_insert_with(|| self.create_pipeline(key))
            .clone()
    }

    // Vertices are in the OpenCV camera frame projected to clip space with y flipped, so an
    // outward triangle wound counter-clockwise in the mesh stays counter-clockwise on screen.
    fn create_pipeline(&self, key: PipelineKey) -> wgpu::RenderPipeline {
        let constants = [
            ("PATTERNED", f64::from(u8::from(key.patterned))),
            ("METAL", f64::from(u8::from(key.metal))),
        ];
        self.ctx
            .device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("pbr"),
                layout: Some(&self.layout),
                vertex: wgpu::VertexState {
                    module: &self.shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: key.cull.then_some(wgpu::Face::Back),
                    front_face: wgpu::FrontFace::Ccw,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &self.shader,
                    entry_point: Some("fs_main"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        ..Default::default()
                    },
                    targets: &[Some(COLOR_FORMAT.into()), Some(ID_FORMAT.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
    }

    /// Uploads a mesh (smooth normals); returns its index. A closed, outward-facing mesh
    /// ([`TriMeshData::is_closed_outward`]) has its back faces culled, which cannot change the
    /// picture seen from outside it.
    pub fn add_mesh(&mut self, mesh: &TriMeshData) -> usize {
        let (pos, nrm) = smooth_normals(mesh);
        let verts: Vec<Vertex> = pos
            .iter()
            .zip(&nrm)
            .map(|(p, n)| Vertex { pos: *p, nrm: *n })
            .collect();
        let centroids = pos
            .chunks_exact(3)
            .map(|t| std::array::from_fn(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0))
            .collect();
        use wgpu::util::DeviceExt;
        let vertices = self
            .ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(&verts),
                usage: wgpu::BufferUsages::VERTEX,
            });
        self.meshes.push(GpuMesh {
            vertices,
            closed: mesh.is_closed_outward(),
            centroids,
        });
        self.meshes.len() - 1
    }

    /// Every object's triangles ordered nearest first (by centroid depth; a stable sort, so
    /// the order depends on the pose only): the depth test then rejects hidden fragments
    /// before they are shaded. Returns the indices and each object's range in them.
    fn triangle_order(
        &self,
        camera_from_world: &Isometry3<f64>,
        objects: &[RenderObject],
    ) -> (Vec<u32>, Vec<std::ops::Range<u32>>) {
        let mut indices = Vec::new();
        let mut ranges = Vec::with_capacity(objects.len());
        let mut order: Vec<(f32, u32)> = Vec::new();
        for o in objects {
            let m = (camera_from_world * o.pose).to_homogeneous().cast::<f32>();
            let (r, t) = (m.fixed_view::<1, 3>(2, 0), m[(2, 3)]);
            order.clear();
            order.extend(
                self.meshes[o.mesh]
                    .centroids
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (r[0] * c[0] + r[1] * c[1] + r[2] * c[2] + t, i as u32)),
            );
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
            let start = indices.len() as u32;
            indices.extend(
                order
                    .iter()
                    .flat_map(|&(_, i)| [3 * i, 3 * i + 1, 3 * i + 2]),
            );
            ranges.push(start..indices.len() as u32);
        }
        (indices, ranges)
    }

    /// Renders the objects seen from `world_from_camera` (OpenCV camera frame) and reads the
    /// colour and id targets back.
    pub fn render(
        &self,
        world_from_camera: &Isometry3<f64>,
        objects: &[RenderObject],
        setup: &SceneSetup,
    ) -> Result<Frame, CameraError> {
        let pending = self.submit(world_from_camera, objects, setup)?;
        self.finish(pending)
    }

    /// Encodes and submits a frame without waiting for it: two frames can be in flight, so
    /// the caller can submit frame N + 1 before [`Renderer::finish`]ing frame N.
    pub fn submit(
        &self,
        world_from_camera: &Isometry3<f64>,
        objects: &[RenderObject],
        setup: &SceneSetup,
    ) -> Result<PendingFrame, CameraError> {
        self.submit_region(world_from_camera, objects, setup, None)
    }

    /// As [`Renderer::submit`], reading back only `region` = [x, y, w, h] (px): the rest of the
    /// frame is the background colour and id 0. For a single object on a plain background,
    /// where everything outside the object's projected box is background anyway.
    pub fn submit_region(
        &self,
        world_from_camera: &Isometry3<f64>,
        objects: &[RenderObject],
        setup: &SceneSetup,
        region: Option<[u32; 4]>,
    ) -> Result<PendingFrame, CameraError> {
        let (fw, fh) = (self.intrinsics.width, self.intrinsics.height);
        let region = match region {
            Some([x, y, w, h]) if w > 0 && h > 0 && x + w <= fw && y + h <= fh => [x, y, w, h],
            Some(r) => {
                return Err(CameraError::Invalid(format!(
                    "read-back region {r:?} is empty or outside the {fw}x{fh} image"
                )));
            }
            None => [0, 0, fw, fh],
        };
        if objects.len() > MAX_OBJECTS {
            return Err(CameraError::Invalid(format!(
                "{} objects: at most {MAX_OBJECTS} per frame",
                objects.len()
            )));
        }
        let camera_from_world = world_from_camera.inverse();
        let mut fu = FrameUniform::zeroed();
        fu.proj = cols(&self.intrinsics.projection(NEAR, FAR));
        let env_yaw = nalgebra::UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            setup.environment_yaw as f64,
        );
        fu.env_from_camera = cols(&(env_yaw * world_from_camera.rotation).to_homogeneous());
        fu.sh = self.irradiance_sh;
        for (i, l) in setup.lights.iter().take(4).enumerate() {
            let d = camera_from_world.rotation
                * l.direction.try_normalize(1e-12).unwrap_or_else(Vector3::z);
            fu.light_dir[i] = [d.x as f32, d.y as f32, d.z as f32, 0.0];
            fu.light_col[i] = [l.color[0], l.color[1], l.color[2], 0.0];
        }
        fu.params = [
            setup.lights.len().min(4) as f32,
            setup.environment,
            setup.exposure,
            0.0,
        ];
        self.ctx
            .queue
            .write_buffer(&self.frame_buf, 0, bytemuck::bytes_of(&fu));
        for (k, o) in objects.iter().enumerate() {
            if o.mesh >= self.meshes.len() {
                return Err(CameraError::Invalid(format!(
                    "object {k} names mesh {} of {}",
                    o.mesh,
                    self.meshes.len()
                )));
            }
            let m = (camera_from_world * o.pose).to_homogeneous();
            let mut ou = ObjectUniform::zeroed();
            ou.camera_from_object = cols(&m);
            ou.normal_mat = cols(&(camera_from_world.rotation * o.pose.rotation).to_homogeneous());
            let c = o.material.base_color;
            ou.base_color = [c[0], c[1], c[2], 1.0];
            ou.mat = [
                o.material.metallic,
                o.material.roughness,
                o.material.pattern.index() as f32,
                o.material.pattern_scale,
            ];
            ou.id = [o.id, 0, 0, 0];
            ou.env = specular_layers(o.material.roughness);
            self.ctx.queue.write_buffer(
                &self.object_buf,
                k as u64 * OBJECT_STRIDE,
                bytemuck::bytes_of(&ou),
            );
        }
        let (indices, ranges) = self.triangle_order(&camera_from_world, objects);
        let bytes = (indices.len() * 4) as u64;
        if self.index_buf.borrow().size() < bytes {
            *self.index_buf.borrow_mut() =
                index_buffer(&self.ctx.device, bytes.next_power_of_two());
        }
        let index_buf = self.index_buf.borrow();
        if bytes > 0 {
            self.ctx
                .queue
                .write_buffer(&index_buf, 0, bytemuck::cast_slice(&indices));
        }
        let Background::Color(bg) = setup.background;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let color_view = self.color.create_view(&Default::default());
            let id_view = self.ids.create_view(&Default::default());
            // The clear colour is written as is into an sRGB target: pass it linear.
            let lin = |c: f32| {
                if c <= 0.04045 {
                    c / 12.92
                } else {
                    ((c + 0.055) / 1.055).powf(2.4)
                }
            };
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[
                    Some(wgpu::RenderPassColorAttachment {
                        view: &color_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color {
                                r: lin(bg[0]) as f64,
                                g: lin(bg[1]) as f64,
                                b: lin(bg[2]) as f64,
                                a: 1.0,
                            }),
                            store: wgpu::StoreOp::Store,
                        },
                    }),
                    Some(wgpu::RenderPassColorAttachment {
                        view: &id_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    }),
                ],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_bg, &[]);
            if bytes > 0 {
                pass.set_index_buffer(index_buf.slice(..bytes), wgpu::IndexFormat::Uint32);
            }
            for (k, (o, range)) in objects.iter().zip(ranges).enumerate() {
                let mesh = &self.meshes[o.mesh];
                pass.set_pipeline(&self.pipeline(PipelineKey::new(mesh.closed, &o.material)));
                pass.set_bind_group(1, &self.object_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.draw_indexed(range, 0, 0..1);
            }
        }
        let [rx, ry, w, h] = region;
        let row = padded_row(w, 4);
        let slot = self.next_slot.get();
        self.next_slot.set(1 - slot);
        for (tex, buf) in [
            (&self.color, &self.readback[slot][0]),
            (&self.ids, &self.readback[slot][1]),
        ] {
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x: rx, y: ry, z: 0 },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
        }
        let submission = self.ctx.queue.submit([enc.finish()]);
        let background = bg.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
        Ok(PendingFrame {
            slot,
            submission,
            region,
            background,
        })
    }

    /// Waits for a submitted frame and reads it back (frames must be finished in submission
    /// order, and at most two may be pending).
    pub fn finish(&self, pending: PendingFrame) -> Result<Frame, CameraError> {
        self.finish_reusing(pending, None)
    }

    /// As [`Renderer::finish`], writing into the buffers of a frame that is no longer needed
    /// (a dataset recycles them: no page faults for two fresh megabytes a frame).
    pub fn finish_reusing(
        &self,
        pending: PendingFrame,
        reuse: Option<Frame>,
    ) -> Result<Frame, CameraError> {
        let (fw, fh) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let [rx, ry, w, h] = pending.region;
        let row = padded_row(w, 4);
        let [color_buf, id_buf] = &self.readback[pending.slot];
        let color_bytes = self.read(color_buf, &pending.submission, row, w * 4, h)?;
        let id_bytes = self.read(id_buf, &pending.submission, row, w * 4, h)?;
        let (rx, ry, w, h) = (rx as usize, ry as usize, w as usize, h as usize);
        let (mut rgb, mut ids) = reuse.map(|f| (f.rgb, f.ids)).unwrap_or_default();
        fill_repeating(&mut rgb, &pending.background, fw * fh);
        ids.clear();
        ids.resize(fw * fh, 0);
        for y in 0..h {
            let dst = (ry + y) * fw + rx;
            let src = &color_bytes[y * w * 4..(y + 1) * w * 4];
            for (x, p) in src.chunks_exact(4).enumerate() {
                rgb[(dst + x) * 3..(dst + x) * 3 + 3].copy_from_slice(&p[..3]);
            }
            for (x, b) in id_bytes[y * w * 4..(y + 1) * w * 4]
                .chunks_exact(4)
                .enumerate()
            {
                ids[dst + x] = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        Ok(Frame {
            width: fw as u32,
            height: fh as u32,
            rgb,
            ids,
        })
    }

    fn read(
        &self,
        buf: &wgpu::Buffer,
        submission: &wgpu::SubmissionIndex,
        padded: u32,
        row_bytes: u32,
        rows: u32,
    ) -> Result<Vec<u8>, CameraError> {
        let slice = buf.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        // Wait for this frame's submission only: the next one may still be rendering.
        self.ctx
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission.clone()),
                timeout: None,
            })
            .map_err(|e| CameraError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| CameraError::Readback(e.to_string()))?
            .map_err(|e| CameraError::Readback(e.to_string()))?;
        let mut out = Vec::with_capacity((row_bytes * rows) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| CameraError::Readback(e.to_string()))?;
            for r in 0..rows as usize {
                let start = r * padded as usize;
                out.extend_from_slice(&data[start..start + row_bytes as usize]);
            }
        }
        buf.unmap();
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn fill_repeating_writes_whole_copies() {
        let mut buf = vec![9u8; 4];
        super::fill_repeating(&mut buf, &[1, 2, 3], 5);
        assert_eq!(buf, [1, 2, 3].repeat(5));
        super::fill_repeating(&mut buf, &[7, 8, 9], 0);
        assert!(buf.is_empty());
        super::fill_repeating(&mut buf, &[4, 5, 6], 1);
        assert_eq!(buf, [4, 5, 6]);
    }
}
