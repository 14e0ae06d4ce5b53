//! The part's ambient occlusion, baked once per part into a 32³ volume around it: at each
//! point near its surface, the share of directions that escape the part (rays cast against its
//! mesh). The shader reads it a cell out along the surface's normal, so that a bore, a groove
//! or the corner under a flange is as dark as the light that reaches into it — what a shadow
//! map of point lights and a sphere's occlusion cannot draw.

use crate::assets::TriMeshData;
use rapier3d::parry::query::{PointQuery, Ray, RayCast};
use rapier3d::parry::shape::{FeatureId, TriMesh};

/// Texels a side.
pub(super) const N: usize = 32;
/// Rays per texel.
const RAYS: usize = 32;

/// The volume on the GPU and where it lies in its mesh's frame.
pub(super) struct Occlusion {
    pub view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    texture: wgpu::Texture,
    /// The mesh index it was baked for (objects drawing it read it).
    pub mesh: Option<usize>,
    /// The volume's corner (mesh frame, m), and how far out along the normal the shader reads.
    pub origin: [f32; 4],
    /// 1 / the volume's size along each axis (1/m).
    pub inv_extent: [f32; 4],
}

impl Occlusion {
    /// An empty volume: nothing is occluded until [`Occlusion::set`].
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Self {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("occlusion"),
            size: wgpu::Extent3d {
                width: N as u32,
                height: N as u32,
                depth_or_array_layers: N as u32,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D3,
            format: wgpu::TextureFormat::R8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("occlusion"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let view = texture.create_view(&Default::default());
        let out = Self {
            view,
            sampler,
            texture,
            mesh: None,
            origin: [0.0; 4],
            inv_extent: [0.0; 4],
        };
        out.upload(queue, &vec![255; N * N * N]);
        out
    }

    fn upload(&self, queue: &wgpu::Queue, texels: &[u8]) {
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            texels,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(N as u32),
                rows_per_image: Some(N as u32),
            },
            wgpu::Extent3d {
                width: N as u32,
                height: N as u32,
                depth_or_array_layers: N as u32,
            },
        );
    }

    /// Bakes `mesh` (uploaded as `index`) and makes it the occluded mesh; a mesh that is not a
    /// closed, outward-facing solid is left unoccluded (inside and outside are not defined).
    pub fn set(&mut self, queue: &wgpu::Queue, index: usize, mesh: &TriMeshData) {
        let Some(baked) = baked(mesh) else {
            self.mesh = None;
            return;
        };
        self.upload(queue, &baked.texels);
        self.mesh = Some(index);
        let cell = (0..3).map(|k| baked.extent[k]).fold(0.0, f64::max) / N as f64;
        self.origin = [
            baked.origin[0] as f32,
            baked.origin[1] as f32,
            baked.origin[2] as f32,
            cell as f32,
        ];
        self.inv_extent = [
            (1.0 / baked.extent[0]) as f32,
            (1.0 / baked.extent[1]) as f32,
            (1.0 / baked.extent[2]) as f32,
            0.0,
        ];
    }
}

/// [`bake`], once per mesh per process: the dataset's renderers (one per core on a software
/// rasteriser) share one part.
fn baked(mesh: &TriMeshData) -> Option<std::sync::Arc<Baked>> {
    use std::collections::HashMap;
    use std::hash::{Hash, Hasher};
    type Cache = std::sync::Mutex<HashMap<u64, Option<std::sync::Arc<Baked>>>>;
    static CACHE: std::sync::OnceLock<Cache> = std::sync::OnceLock::new();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for v in &mesh.vertices {
        [v.x, v.y, v.z].map(f64::to_bits).hash(&mut h);
    }
    mesh.triangles.hash(&mut h);
    let key = h.finish();
    let cache = CACHE.get_or_init(Default::default);
    // Held while baking: a second renderer of the same part waits for the first's volume.
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    map.entry(key)
        .or_insert_with(|| bake(mesh).map(std::sync::Arc::new))
        .clone()
}

/// A baked volume: corner, size (m) and texels (x fastest, 255 = every direction escapes).
pub(super) struct Baked {
    pub origin: [f64; 3],
    pub extent: [f64; 3],
    pub texels: Vec<u8>,
}

/// Fibonacci-sphere directions.
fn directions() -> Vec<rapier3d::math::Vector> {
    (0..RAYS)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / RAYS as f32;
            let r = (1.0 - z * z).sqrt();
            let phi = i as f32 * 2.399_963;
            rapier3d::math::Vector::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// The share of a sphere of directions from each texel centre that escapes the mesh (0 inside
/// it), doubled and clamped so that a point on a flat open face reads 1. Texels further than
/// two cells from the surface are never read and are left at 1.
pub(super) fn bake(mesh: &TriMeshData) -> Option<Baked> {
    if !mesh.is_closed_outward() || mesh.triangles.is_empty() {
        return None;
    }
    let (lo, hi) = mesh.bounds();
    let size = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    // One and a half cells of margin, so that a read a cell out stays inside.
    let pad = 1.5 * size / (N as f64 - 3.0);
    let origin: [f64; 3] = std::array::from_fn(|k| lo[k] - pad);
    let extent: [f64; 3] = std::array::from_fn(|k| hi[k] - lo[k] + 2.0 * pad);
    let vertices: Vec<rapier3d::math::Vector> = (mesh.vertices.iter())
        .map(|v| rapier3d::math::Vector::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    let surface = TriMesh::new(vertices, mesh.triangles.clone()).ok()?;
    let normals: Vec<nalgebra::Vector3<f64>> = (mesh.triangles.iter())
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            (b - a).cross(&(c - a))
        })
        .collect();
    let dirs = directions();
    let reach = (extent[0].powi(2) + extent[1].powi(2) + extent[2].powi(2)).sqrt() as f32;
    let cell = size / N as f64;
    let texel = |i: usize| -> u8 {
        let (x, y, z) = (i % N, (i / N) % N, i / (N * N));
        let p: [f64; 3] = [x, y, z].map(|c| c as f64 + 0.5);
        let p: [f64; 3] = std::array::from_fn(|k| origin[k] + p[k] / N as f64 * extent[k]);
        let at = rapier3d::math::Vector::new(p[0] as f32, p[1] as f32, p[2] as f32);
        if surface.distance_to_local_point(at, false) > (2.0 * cell) as f32 {
            return 255;
        }
        let (mut escaped, mut inside) = (0usize, 0usize);
        for d in &dirs {
            match surface.cast_local_ray_and_get_normal(&Ray::new(at, *d), reach, false) {
                None => escaped += 1,
                Some(hit) => {
                    // Meeting a face from behind: the ray started inside the solid.
                    let face = match hit.feature {
                        FeatureId::Face(f) => f as usize % normals.len(),
                        _ => continue,
                    };
                    let n = normals[face];
                    if n.x * d.x as f64 + n.y * d.y as f64 + n.z * d.z as f64 > 0.0 {
                        inside += 1;
                    }
                }
            }
        }
        if 2 * inside > RAYS {
            return 0;
        }
        ((2.0 * escaped as f64 / RAYS as f64).min(1.0) * 255.0).round() as u8
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let total = N * N * N;
    let per = total.div_ceil(threads);
    let mut texels = vec![0u8; total];
    std::thread::scope(|s| {
        for (t, chunk) in texels.chunks_mut(per).enumerate() {
            let texel = &texel;
            s.spawn(move || {
                for (k, v) in chunk.iter_mut().enumerate() {
                    *v = texel(t * per + k);
                }
            });
        }
    });
    Some(Baked {
        origin,
        extent,
        texels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bore_is_darker_than_the_outside_and_the_solid_is_dark() {
        let part = crate::assets::PartModel::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("sim/parts/brass_bushing/part.yaml"),
        )
        .expect("part");
        let b = bake(&part.mesh).expect("closed");
        let read = |p: [f64; 3]| {
            let i: [usize; 3] =
                std::array::from_fn(|k| ((p[k] - b.origin[k]) / b.extent[k] * N as f64) as usize);
            b.texels[i[0] + N * (i[1] + N * i[2])]
        };
        // At mid-height a cell from the bore's wall, the same beside the shank, and inside
        // the wall between them.
        let (lo, hi) = part.mesh.bounds();
        let mid = 0.5 * (lo[2] + hi[2]);
        let radius = |v: &nalgebra::Point3<f64>| v.x.hypot(v.y);
        let bore_r = part
            .mesh
            .vertices
            .iter()
            .map(radius)
            .fold(f64::MAX, f64::min);
        let shank_r = (part.mesh.vertices.iter())
            .filter(|v| (v.z - mid).abs() < 0.3 * (hi[2] - lo[2]) || v.z > hi[2] - 1e-6)
            .map(radius)
            .fold(0.0, f64::max);
        let cell = b.extent[2] / N as f64;
        let bore = read([bore_r - cell, 0.0, mid]);
        let outside = read([shank_r + cell, 0.0, mid]);
        let wall = read([0.5 * (bore_r + shank_r), 0.0, mid]);
        assert!(bore < 90, "bore reads {bore}");
        assert!(outside > 200, "outside reads {outside}");
        assert_eq!(wall, 0, "the wall reads {wall}");
    }
}
