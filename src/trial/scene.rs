//! The cell's camera: the scenario's camera renders the table, the tray and the part as the
//! physics world has them (the arm is outside the camera's view at capture time and not drawn).

use crate::assets::{PartModel, TriMeshData};
use crate::camera::{
    CameraError, Distortion, Frame, GpuContext, Intrinsics, Material, PixelMap, RenderObject,
    Renderer, SceneSetup,
};
use crate::scenario::Scenario;
use nalgebra::Isometry3;

/// Instance id of the part in the id target.
pub const PART_ID: u32 = 1;

/// The camera of the cell with its meshes uploaded.
pub struct CellCamera {
    renderer: Renderer,
    part_mesh: usize,
    /// The part's bounding sphere (part frame), for its shadows.
    part_sphere: (nalgebra::Point3<f64>, f64),
    /// The part's material, as in the dataset.
    part_material: Material,
    boxes: Vec<(usize, Isometry3<f64>, Material)>,
    /// `world_from_camera`.
    pub world_from_camera: Isometry3<f64>,
    /// The lens: its distortion, the map from the covering pinhole render to the camera's
    /// image, and the map that rectifies the camera's image back to K.
    lens: Option<(Distortion, PixelMap, PixelMap)>,
}

impl CellCamera {
    /// Sets up the renderer for the scenario's camera (intrinsics `k`, lens `distortion`),
    /// table, tray and part. With a distortion the scene is rendered by a pinhole camera of the
    /// same focal lengths that covers the lens's field of view, then distorted onto `k`'s image.
    pub fn new(
        scenario: &Scenario,
        k: Intrinsics,
        distortion: Option<Distortion>,
        part: &PartModel,
    ) -> Result<Self, CameraError> {
        let cam = scenario.file.camera.as_ref().ok_or_else(|| {
            CameraError::Invalid(
                "the scenario has no `camera` section: `simrig run` needs the cell camera".into(),
            )
        })?;
        let world_from_camera = cam.pose.isometry();
        crate::camera::prefetch_environment();
        let (render_k, lens) = match distortion {
            Some(d) => {
                let pinhole = d.covering_pinhole(&k);
                let to_camera = PixelMap::distorting(&d, &k, &pinhole);
                (pinhole, Some((d, to_camera, PixelMap::rectifying(&d, &k))))
            }
            None => (k, None),
        };
        let mut renderer = Renderer::new(GpuContext::new()?, render_k)?;
        let part_mesh = renderer.add_part_mesh(&part.mesh);
        let mut boxes = Vec::new();
        let (tc, th) = crate::world::table_box(&scenario.file.cell);
        let mut table = Material::plastic([0.55, 0.5, 0.45], 0.7);
        table.pattern = crate::camera::Pattern::Noise;
        table.pattern_scale = 30.0;
        let m = renderer.add_mesh(&TriMeshData::cuboid(th));
        boxes.push((m, Isometry3::translation(tc[0], tc[1], tc[2]), table));
        let tray = Material::plastic([0.2, 0.35, 0.6], 0.5);
        for (c, h) in crate::world::tray_boxes(&scenario.file.cell) {
            let m = renderer.add_mesh(&TriMeshData::cuboid(h));
            boxes.push((m, Isometry3::translation(c[0], c[1], c[2]), tray));
        }
        Ok(Self {
            renderer,
            part_mesh,
            part_sphere: crate::camera::bounding_sphere(&part.mesh),
            part_material: part.material.render(),
            boxes,
            world_from_camera,
            lens,
        })
    }

    /// The lens distortion (none: a pinhole camera).
    pub fn distortion(&self) -> Distortion {
        self.lens.as_ref().map(|l| l.0).unwrap_or_default()
    }

    /// The camera's RGB image rectified to the pinhole K (as it is without a distortion).
    pub fn rectify(&self, rgb: Vec<u8>) -> Vec<u8> {
        match &self.lens {
            Some((_, _, rectify)) => rectify.rgb(&rgb),
            None => rgb,
        }
    }

    /// The adapter that renders.
    pub fn adapter(&self) -> &str {
        self.renderer.adapter_name()
    }

    /// Renders the cell with the part at `world_from_part`.
    pub fn capture(&self, world_from_part: &Isometry3<f64>) -> Result<Frame, CameraError> {
        let mut objects: Vec<RenderObject> = self
            .boxes
            .iter()
            .enumerate()
            .map(|(i, (m, p, mat))| RenderObject {
                mesh: *m,
                pose: *p,
                material: *mat,
                id: 10 + i as u32,
            })
            .collect();
        objects.push(RenderObject {
            mesh: self.part_mesh,
            pose: *world_from_part,
            material: self.part_material,
            id: PART_ID,
        });
        let mut setup = SceneSetup::default();
        setup.shadows_around(world_from_part, self.part_sphere, PART_ID);
        // The part stands on the table: the metal mirrors it below the horizon.
        let table = self.boxes[0].2;
        setup.ground =
            Some(setup.floor_radiance(table.base_color.map(|c| c * table.pattern.mean())));
        let frame = (self.renderer).render(&self.world_from_camera, &objects, &setup)?;
        Ok(match &self.lens {
            Some((_, to_camera, _)) => Frame {
                width: to_camera.width,
                height: to_camera.height,
                rgb: to_camera.rgb(&frame.rgb),
                ids: to_camera.labels(&frame.ids),
            },
            None => frame,
        })
    }
}
