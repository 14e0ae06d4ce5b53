//! The offscreen renderer: meshes, materials and lights in, colour + instance ids + depth out.

use super::context::{CameraError, GpuContext};
use super::intrinsics::Intrinsics;
pub use super::objects::{
    Background, Frame, Light, Material, Occluder, Pattern, RenderObject, SHADOW_SOFTNESS,
    SceneSetup, ShadowFocus, ToneCurve, bounding_sphere,
};
use super::resources;

mod normals;
mod occlusion;
mod readback;
mod shadow;
use crate::assets::TriMeshData;
use bytemuck::{Pod, Zeroable};
use nalgebra::{Isometry3, Matrix4, Vector3};
pub use normals::smooth_normals;

pub(super) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
pub(super) const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
pub(super) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const MAX_OBJECTS: usize = 64;
const OBJECT_STRIDE: u64 = 256;
const NEAR: f64 = 0.01;
const FAR: f64 = 20.0;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FrameUniform {
    proj: [[f32; 4]; 4],
    env_from_camera: [[f32; 4]; 4],
    light_dir: [[f32; 4]; 4],
    light_col: [[f32; 4]; 4],
    params: [f32; 4],
    sh: [[f32; 4]; 9],
    shadow_from_camera: [[f32; 4]; 4],
    occluder: [f32; 4],
    sky: [f32; 4],
    ground: [f32; 4],
    ao_origin: [f32; 4],
    ao_inv_extent: [f32; 4],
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
    /// The mesh reads the part's occlusion volume.
    occluded: bool,
    /// The frame's tone curve.
    tone: ToneCurve,
}

impl PipelineKey {
    fn new(closed: bool, m: &Material, occluded: bool, tone: ToneCurve) -> Self {
        Self {
            cull: closed,
            patterned: m.pattern != Pattern::Plain,
            metal: m.metallic >= 1.0,
            occluded,
            tone,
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
    shadow: shadow::ShadowMap,
    /// The part's ambient-occlusion volume ([`Renderer::add_part_mesh`]).
    occlusion: occlusion::Occlusion,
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

/// Bytes per row padded to wgpu's 256-byte copy alignment.
pub(super) fn padded_row(width: u32, bytes_per_pixel: u32) -> u32 {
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
        let (frame_layout, object_layout) = resources::bind_group_layouts(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let index_buf = std::cell::RefCell::new(index_buffer(device, 4096));
        let uniform = |size: u64| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let frame_buf = uniform(std::mem::size_of::<FrameUniform>() as u64);
        let object_buf = uniform(OBJECT_STRIDE * MAX_OBJECTS as u64);
        let (env_view, env_sampler) = resources::environment(&ctx);
        let shadow = shadow::ShadowMap::new(device, &object_layout);
        let occlusion = occlusion::Occlusion::new(device, &ctx.queue);
        let frame_bg = resources::frame_bind_group(
            device,
            &frame_layout,
            &frame_buf,
            [
                (&env_view, &env_sampler),
                (&shadow.view, &shadow.sampler),
                (&occlusion.view, &occlusion.sampler),
            ],
        );
        let object_bg = resources::object_bind_group(
            device,
            &object_layout,
            &object_buf,
            std::mem::size_of::<ObjectUniform>() as u64,
        );
        let targets = resources::Targets::new(device, &intrinsics);
        let irradiance_sh = *super::environment::irradiance_sh();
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
            color: targets.color,
            ids: targets.ids,
            depth: targets.depth,
            readback: targets.readback,
            next_slot: std::cell::Cell::new(0),
            meshes: Vec::new(),
            shadow,
            occlusion,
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
            ("OCCLUDED", f64::from(u8::from(key.occluded))),
            ("TONE", f64::from(key.tone.index())),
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

    /// Uploads the part's mesh as [`Renderer::add_mesh`] does, and bakes its ambient occlusion
    /// (its bore, the corner under its flange) into the volume its pixels read: one part per
    /// renderer, the last one added (a mesh that is not a closed solid is drawn unoccluded).
    pub fn add_part_mesh(&mut self, mesh: &TriMeshData) -> usize {
        let index = self.add_mesh(mesh);
        self.occlusion.set(&self.ctx.queue, index, mesh);
        index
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
        let region = readback::checked(region, (fw, fh), objects, self.meshes.len(), MAX_OBJECTS)?;
        let camera_from_world = world_from_camera.inverse();
        let light_clip = self.write_frame_uniform(world_from_camera, setup);
        let occluder = setup.occluder.map(|o| o.id);
        self.write_object_uniforms(&camera_from_world, objects, occluder);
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
        if let Some(lc) = light_clip {
            let meshes: Vec<_> = (self.meshes.iter())
                .map(|m| (&m.vertices, 3 * m.centroids.len() as u32))
                .collect();
            (self.shadow).draw(
                &self.ctx.queue,
                &mut enc,
                &lc,
                objects,
                &meshes,
                &self.object_bg,
            );
        }
        self.draw(
            &mut enc,
            (bg, setup.tone),
            objects,
            &ranges,
            &index_buf,
            bytes,
        );
        let slot = self.next_slot.get();
        self.next_slot.set(1 - slot);
        self.copy_region(&mut enc, slot, region);
        let submission = self.ctx.queue.submit([enc.finish()]);
        let background = bg.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
        Ok(PendingFrame {
            slot,
            submission,
            region,
            background,
        })
    }

    /// The frame's uniforms: projection, environment orientation, lights, exposure, and the
    /// key light's shadow projection, which it returns (`light_clip_from_camera`) when the
    /// scene has a shadow focus.
    fn write_frame_uniform(
        &self,
        world_from_camera: &Isometry3<f64>,
        setup: &SceneSetup,
    ) -> Option<Matrix4<f64>> {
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
        let light_clip = match (setup.shadow, setup.lights.first()) {
            (Some(f), Some(key)) => Some(
                shadow::light_clip_from_world(&key.direction, &f.centre, f.radius)
                    * world_from_camera.to_homogeneous(),
            ),
            _ => None,
        };
        fu.shadow_from_camera = cols(&light_clip.unwrap_or_else(Matrix4::identity));
        if let Some(o) = setup.occluder {
            let c = camera_from_world * o.centre;
            fu.occluder = [c.x as f32, c.y as f32, c.z as f32, o.radius as f32];
        }
        let [r, g, b] = setup.sky;
        fu.sky = [r, g, b, 0.0];
        let [r, g, b] = setup
            .ground
            .unwrap_or(super::environment::STUDIO_FLOOR.map(|c| c * setup.environment));
        // The penumbra in shadow-map texels.
        let soft = setup.shadow.map_or(1.0, |f| {
            (f.softness * shadow::SIZE as f64 / (2.0 * f.radius)).max(1.0)
        });
        fu.ground = [r, g, b, soft as f32];
        fu.ao_origin = self.occlusion.origin;
        fu.ao_inv_extent = self.occlusion.inv_extent;
        fu.params = [
            setup.lights.len().min(4) as f32,
            setup.environment,
            setup.exposure,
            if light_clip.is_some() { 1.0 } else { 0.0 },
        ];
        self.ctx
            .queue
            .write_buffer(&self.frame_buf, 0, bytemuck::bytes_of(&fu));
        light_clip
    }

    /// Every object's uniforms (pose, material, id, whether it is the occluder) at its dynamic
    /// offset.
    fn write_object_uniforms(
        &self,
        camera_from_world: &Isometry3<f64>,
        objects: &[RenderObject],
        occluder: Option<u32>,
    ) {
        for (k, o) in objects.iter().enumerate() {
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
            ou.id = [o.id, u32::from(occluder == Some(o.id)), 0, 0];
            ou.env = super::environment::specular_layers(o.material.roughness);
            self.ctx.queue.write_buffer(
                &self.object_buf,
                k as u64 * OBJECT_STRIDE,
                bytemuck::bytes_of(&ou),
            );
        }
    }

    /// The render pass: colour and id targets cleared, every object drawn with its pipeline.
    fn draw(
        &self,
        enc: &mut wgpu::CommandEncoder,
        (bg, tone): ([f32; 3], ToneCurve),
        objects: &[RenderObject],
        ranges: &[std::ops::Range<u32>],
        index_buf: &wgpu::Buffer,
        bytes: u64,
    ) {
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
        let clear = wgpu::Color {
            r: lin(bg[0]) as f64,
            g: lin(bg[1]) as f64,
            b: lin(bg[2]) as f64,
            a: 1.0,
        };
        let target = |view, clear| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: None,
            color_attachments: &[
                target(&color_view, clear),
                target(&id_view, wgpu::Color::TRANSPARENT),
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
            let occluded = self.occlusion.mesh == Some(o.mesh);
            let key = PipelineKey::new(mesh.closed, &o.material, occluded, tone);
            pass.set_pipeline(&self.pipeline(key));
            pass.set_bind_group(1, &self.object_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.draw_indexed(range.clone(), 0, 0..1);
        }
    }

    /// Copies `region` of the colour and id targets into readback slot `slot`.
    fn copy_region(&self, enc: &mut wgpu::CommandEncoder, slot: usize, region: [u32; 4]) {
        let [rx, ry, w, h] = region;
        let row = padded_row(w, 4);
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
    }
}
