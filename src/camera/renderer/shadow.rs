//! The key light's shadow: an orthographic depth map seen from light 0 over the scene's shadow
//! focus ([`super::SceneSetup::shadow`]), drawn before the frame and sampled with a 3×3
//! percentage-closer filter by the frame's shader. Without a focus nothing is drawn and every
//! fragment is lit, as before.

use super::{DEPTH_FORMAT, OBJECT_STRIDE, RenderObject, Vertex};
use nalgebra::{Isometry3, Matrix4, Point3, Vector3};

/// The shadow map's size (texels a side).
pub(super) const SIZE: u32 = 1024;

/// The shadow map and what draws it.
pub(super) struct ShadowMap {
    pub view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

impl ShadowMap {
    pub fn new(device: &wgpu::Device, object_layout: &wgpu::BindGroupLayout) -> Self {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow"),
            size: wgpu::Extent3d {
                width: SIZE,
                height: SIZE,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("shadow"),
            size: 64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let pipeline = pipeline(device, &layout, object_layout);
        Self {
            view: texture.create_view(&Default::default()),
            sampler,
            pipeline,
            uniform,
            bind_group,
        }
    }

    /// Draws `objects` into the map as light 0 sees them; `light_clip_from_camera` is the
    /// matrix the frame's shader projects with.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        enc: &mut wgpu::CommandEncoder,
        light_clip_from_camera: &Matrix4<f64>,
        objects: &[RenderObject],
        meshes: &[(&wgpu::Buffer, u32)],
        object_bg: &wgpu::BindGroup,
    ) {
        queue.write_buffer(
            &self.uniform,
            0,
            bytemuck::cast_slice(&super::cols(light_clip_from_camera)),
        );
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        for (k, o) in objects.iter().enumerate() {
            let (vertices, count) = meshes[o.mesh];
            pass.set_bind_group(1, object_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
            pass.set_vertex_buffer(0, vertices.slice(..));
            pass.draw(0..count, 0..1);
        }
    }
}

/// Depth only, both faces (a shadow caster open on one side still casts), with a slope-scaled
/// bias against self-shadowing acne.
fn pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    object_layout: &wgpu::BindGroupLayout,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("shadow"),
        source: wgpu::ShaderSource::Wgsl(include_str!("../shadow.wgsl").into()),
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("shadow"),
        bind_group_layouts: &[Some(layout), Some(object_layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("shadow"),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_shadow"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3],
            })],
        },
        primitive: Default::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: wgpu::DepthBiasState {
                constant: 4,
                slope_scale: 2.5,
                clamp: 0.0,
            },
        }),
        multisample: Default::default(),
        fragment: None,
        multiview_mask: None,
        cache: None,
    })
}

/// `light_clip_from_world`: an orthographic view from `towards_light` (world, unit) of the
/// sphere at `centre` with `radius`, depth in wgpu's [0, 1].
pub(super) fn light_clip_from_world(
    towards_light: &Vector3<f64>,
    centre: &Point3<f64>,
    radius: f64,
) -> Matrix4<f64> {
    let d = towards_light
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::z);
    let eye = centre + d * (2.0 * radius);
    let up = if d.z.abs() < 0.9 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let view = Isometry3::look_at_rh(&eye, centre, &up).to_homogeneous();
    let gl = Matrix4::new_orthographic(-radius, radius, -radius, radius, 0.0, 4.0 * radius);
    // OpenGL's depth in [-1, 1] to wgpu's [0, 1].
    let to_unit = Matrix4::new(
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 1.0,
    );
    to_unit * gl * view
}
