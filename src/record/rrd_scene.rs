//! What a rerun recording shows of the cell besides the robot: the table and the tray, the
//! part's mesh, the cell camera as a pinhole in 3D (its images go under it), and the layout
//! (blueprint) the recording opens in.

use super::{RecordError, RrdRecorder};
use crate::assets::PartModel;
use crate::camera::Intrinsics;
use crate::scenario::CellConfig;
use nalgebra::Isometry3;

/// Where the cell camera lives in a recording; its image is `CAMERA/image`.
pub const CAMERA: &str = "world/camera";

impl RrdRecorder {
    /// The table and the tray, static, as solid boxes.
    pub fn log_cell(&self, cell: &CellConfig) -> Result<(), RecordError> {
        let f32s = |v: [f64; 3]| v.map(|x| x as f32);
        let (tc, th) = crate::world::table_box(cell);
        let table = rerun::Boxes3D::from_centers_and_half_sizes([f32s(tc)], [f32s(th)])
            .with_colors([rerun::Color::from_rgb(150, 120, 90)])
            .with_fill_mode(rerun::FillMode::Solid);
        self.rec()
            .log_static("world/table", &table)
            .map_err(|e| self.err(e))?;
        let boxes = crate::world::tray_boxes(cell);
        let tray = rerun::Boxes3D::from_centers_and_half_sizes(
            boxes.iter().map(|b| f32s(b.0)),
            boxes.iter().map(|b| f32s(b.1)),
        )
        .with_colors([rerun::Color::from_rgb(60, 90, 140)])
        .with_fill_mode(rerun::FillMode::Solid);
        self.rec()
            .log_static("world/tray", &tray)
            .map_err(|e| self.err(e))
    }

    /// The part's mesh, static, under `world/part` (whose pose is logged as it moves).
    pub fn log_part_mesh(&self, part: &PartModel) -> Result<(), RecordError> {
        let pos: Vec<[f32; 3]> = part
            .mesh
            .vertices
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        // The material's base colour, linear to sRGB.
        let srgb = |c: f32| (255.0 * c.clamp(0.0, 1.0).powf(1.0 / 2.2)).round() as u8;
        let [r, g, b] = part.material.base_color.map(srgb);
        let mesh = rerun::Mesh3D::new(pos)
            .with_triangle_indices(part.mesh.triangles.clone())
            .with_albedo_factor(rerun::Rgba32::from_rgb(r, g, b));
        self.rec()
            .log_static("world/part/mesh", &mesh)
            .map_err(|e| self.err(e))?;
        self.log_part_grasps(part)
    }

    /// The part's grasps in its frame, each as the line between its two finger contacts (a
    /// declared grasp: its closing axis, 20 mm), the best green and labelled with its score.
    fn log_part_grasps(&self, part: &PartModel) -> Result<(), RecordError> {
        let (mut strips, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new());
        for (i, g) in part.grasps.iter().enumerate() {
            let ends = match &g.quality {
                Some(q) => q.contacts.map(|c| c.map(|v| v as f32)),
                None => [0.01, -0.01].map(|y| {
                    let p = g.part_from_tcp * nalgebra::Point3::new(0.0, y, 0.0);
                    [p.x as f32, p.y as f32, p.z as f32]
                }),
            };
            strips.push(ends.to_vec());
            colours.push(match i {
                0 => rerun::Color::from_rgb(40, 200, 60),
                _ => rerun::Color::from_rgb(150, 150, 150),
            });
            labels.push(match (i, &g.quality) {
                (0, Some(q)) => format!(
                    "{}: score {:.2}, {:.1} mm",
                    g.name,
                    q.score,
                    q.width_m * 1e3
                ),
                (0, None) => g.name.clone(),
                _ => String::new(),
            });
        }
        let lines = rerun::LineStrips3D::new(strips)
            .with_colors(colours)
            .with_labels(labels)
            .with_radii([0.0005]);
        self.rec()
            .log_static("world/part/grasps", &lines)
            .map_err(|e| self.err(e))
    }

    /// The cell camera, static: its pose (`world_from_camera`, OpenCV axes: x right, y down,
    /// z forward) and its pinhole, so its images and the points on them sit under it.
    pub fn log_camera_rig(
        &self,
        world_from_camera: &Isometry3<f64>,
        k: &Intrinsics,
    ) -> Result<(), RecordError> {
        self.rec()
            .log_static(CAMERA, &super::rerun_transform(world_from_camera))
            .map_err(|e| self.err(e))?;
        let pinhole = rerun::Pinhole::from_focal_length_and_resolution(
            [k.fx as f32, k.fy as f32],
            [k.width as f32, k.height as f32],
        )
        .with_principal_point([k.cx as f32, k.cy as f32])
        .with_camera_xyz(rerun::components::ViewCoordinates::RDF)
        .with_image_plane_distance(0.08);
        self.rec()
            .log_static(CAMERA, &pinhole)
            .map_err(|e| self.err(e))
    }

    /// Sends the layout the recording opens in (made active and the application's default).
    pub fn send_blueprint(
        &self,
        blueprint: rerun::blueprint::Blueprint,
    ) -> Result<(), RecordError> {
        blueprint
            .send(self.rec(), rerun::blueprint::BlueprintActivation::default())
            .map_err(|e| self.err(e))
    }
}
