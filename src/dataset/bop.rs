//! The BOP layout (`train_pbr/000000/` with `scene_camera.json`, `scene_gt.json`,
//! `scene_gt_info.json`, `rgb/`, `mask/`, `mask_visib/`; `models/` in millimetres): the writer
//! the dataset stage uses and a reader of the annotations, side by side.

use super::LayoutError;
use crate::assets::{Symmetry, TriMeshData};
use crate::camera::Intrinsics;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// BOP `scene_gt.json` entry of one object: row-major `cam_R_m2c`, `cam_t_m2c` in millimetres.
pub fn bop_gt(camera_from_part: &Isometry3<f64>, obj_id: u32) -> serde_json::Value {
    let r = camera_from_part.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rot: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect();
    let t = camera_from_part.translation.vector * 1000.0;
    serde_json::json!({"cam_R_m2c": rot, "cam_t_m2c": [t.x, t.y, t.z], "obj_id": obj_id})
}

/// BOP `scene_camera.json` entry.
pub fn bop_camera(k: &Intrinsics) -> serde_json::Value {
    let m = k.k();
    let cam_k: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect();
    serde_json::json!({"cam_K": cam_k, "depth_scale": 1.0})
}

/// Bounding box `[x, y, w, h]` of the set pixels (`[-1, -1, 0, 0]` when empty, as BOP writes).
pub fn bbox(mask: &[bool], width: usize) -> [i64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, -1, -1);
    for (i, &m) in mask.iter().enumerate() {
        if m {
            let (x, y) = ((i % width) as i64, (i / width) as i64);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    if x1 < 0 {
        [-1, -1, 0, 0]
    } else {
        [x0, y0, x1 - x0 + 1, y1 - y0 + 1]
    }
}

/// BOP `scene_gt_info.json` entry from the object's full mask (unoccluded) and visible mask.
pub fn bop_gt_info(full: &[bool], visible: &[bool], width: usize) -> serde_json::Value {
    let all = full.iter().filter(|m| **m).count();
    let visib = visible.iter().filter(|m| **m).count();
    serde_json::json!({
        "bbox_obj": bbox(full, width),
        "bbox_visib": bbox(visible, width),
        "px_count_all": all,
        "px_count_valid": all,
        "px_count_visib": visib,
        "visib_fract": if all > 0 { visib as f64 / all as f64 } else { 0.0 },
    })
}

/// The mesh in millimetres (BOP models are in mm).
pub fn scaled(mesh: &TriMeshData, s: f64) -> TriMeshData {
    TriMeshData {
        vertices: mesh
            .vertices
            .iter()
            .map(|p| nalgebra::Point3::from(p.coords * s))
            .collect(),
        triangles: mesh.triangles.clone(),
    }
}

/// The scene folder of the layout (one scene: the dataset is one synthetic sequence).
pub const SCENE: &str = "train_pbr/000000";

/// The folders of the layout, made before the samples are written.
pub const FOLDERS: [&str; 4] = [
    "train_pbr/000000/rgb",
    "train_pbr/000000/mask",
    "train_pbr/000000/mask_visib",
    "models",
];

/// The files of sample `i`: the image, the visible mask and the unoccluded mask.
pub fn sample_paths(dir: &Path, i: usize) -> (PathBuf, PathBuf, PathBuf) {
    let scene = dir.join(SCENE);
    (
        scene.join(format!("rgb/{i:06}.jpg")),
        scene.join(format!("mask_visib/{i:06}_000000.png")),
        scene.join(format!("mask/{i:06}_000000.png")),
    )
}

/// The annotations of a scene, collected as its frames are rendered.
#[derive(Debug, Default)]
pub struct SceneAnnotations {
    camera: serde_json::Map<String, serde_json::Value>,
    gt: serde_json::Map<String, serde_json::Value>,
    gt_info: serde_json::Map<String, serde_json::Value>,
}

impl SceneAnnotations {
    /// Adds frame `index`: the part's pose and its unoccluded and visible masks.
    pub fn add(
        &mut self,
        index: usize,
        k: &Intrinsics,
        camera_from_part: &Isometry3<f64>,
        full: &[bool],
        visible: &[bool],
    ) {
        let key = index.to_string();
        self.camera.insert(key.clone(), bop_camera(k));
        self.gt.insert(
            key.clone(),
            serde_json::json!([bop_gt(camera_from_part, 1)]),
        );
        self.gt_info.insert(
            key,
            serde_json::json!([bop_gt_info(full, visible, k.width as usize)]),
        );
    }

    /// Writes the scene's JSON files, `camera.json` and the model (mm) with its `models_info.json`.
    pub fn write(
        self,
        dir: &Path,
        k: &Intrinsics,
        mesh: &TriMeshData,
        symmetry: &Symmetry,
    ) -> std::io::Result<()> {
        let json =
            |v: serde_json::Value| serde_json::to_vec_pretty(&v).map_err(std::io::Error::other);
        let scene = dir.join(SCENE);
        std::fs::write(scene.join("scene_camera.json"), json(self.camera.into())?)?;
        std::fs::write(scene.join("scene_gt.json"), json(self.gt.into())?)?;
        std::fs::write(scene.join("scene_gt_info.json"), json(self.gt_info.into())?)?;
        let cam = serde_json::json!({"cx": k.cx, "cy": k.cy, "depth_scale": 1.0, "fx": k.fx, "fy": k.fy, "height": k.height, "width": k.width});
        std::fs::write(dir.join("camera.json"), json(cam)?)?;
        let mm = scaled(mesh, 1000.0);
        std::fs::write(
            dir.join("models/obj_000001.ply"),
            super::pvnet::model_ply(&mm),
        )?;
        std::fs::write(
            dir.join("models/models_info.json"),
            json(serde_json::json!({"1": model_info(&mm, symmetry)}))?,
        )
    }
}

/// The `models_info.json` entry of a model in millimetres.
fn model_info(mm: &TriMeshData, symmetry: &Symmetry) -> serde_json::Value {
    let (lo, hi) = mm.bounds();
    let mut info = serde_json::json!({"diameter": mm.diameter(), "min_x": lo[0], "min_y": lo[1], "min_z": lo[2], "size_x": hi[0] - lo[0], "size_y": hi[1] - lo[1], "size_z": hi[2] - lo[2]});
    if let Symmetry::Continuous { axis } = symmetry {
        info["symmetries_continuous"] =
            serde_json::json!([{"axis": [axis.x, axis.y, axis.z], "offset": [0.0, 0.0, 0.0]}]);
    }
    info
}

/// One object's annotation read back from `scene_gt.json`, in metres.
#[derive(Debug, Clone)]
pub struct GroundTruth {
    /// The frame index.
    pub index: usize,
    /// The object id.
    pub obj_id: u32,
    /// `camera_from_part` (the millimetres of the file converted to metres).
    pub camera_from_part: Isometry3<f64>,
}

/// Reads a scene's `scene_gt.json`, in frame order.
pub fn read_scene_gt(dir: &Path) -> Result<Vec<GroundTruth>, LayoutError> {
    let path = dir.join(SCENE).join("scene_gt.json");
    let bad = |message: String| LayoutError::BadFile {
        path: path.clone(),
        message,
    };
    let text = crate::input::read_text_bounded(&path, crate::input::cap::DATA).map_err(|e| {
        LayoutError::Io {
            path: path.clone(),
            cause: e,
        }
    })?;
    #[derive(serde::Deserialize)]
    struct Entry {
        #[serde(rename = "cam_R_m2c")]
        cam_r_m2c: [f64; 9],
        cam_t_m2c: [f64; 3],
        obj_id: u32,
    }
    let raw: std::collections::BTreeMap<String, Vec<Entry>> =
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let mut out = Vec::new();
    for (key, objects) in raw {
        let index: usize = key
            .parse()
            .map_err(|_| bad(format!("`{key}` is not a frame index")))?;
        for e in objects {
            let r = nalgebra::Matrix3::from_row_slice(&e.cam_r_m2c);
            let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix(&r),
            );
            let [x, y, z] = e.cam_t_m2c.map(|v| v / 1000.0);
            out.push(GroundTruth {
                index,
                obj_id: e.obj_id,
                camera_from_part: Isometry3::from_parts(nalgebra::Translation3::new(x, y, z), rot),
            });
        }
    }
    out.sort_by_key(|g| g.index);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_annotations_read_back_in_metres() {
        let dir = tempfile::tempdir().expect("tempdir");
        for f in FOLDERS {
            std::fs::create_dir_all(dir.path().join(f)).expect("folder");
        }
        let k = Intrinsics::new(900.0, 900.0, 319.5, 239.5, 8, 4).expect("intrinsics");
        let mut scene = SceneAnnotations::default();
        let poses: Vec<Isometry3<f64>> = (0..12)
            .map(|i| {
                Isometry3::new(
                    nalgebra::Vector3::new(0.01 * i as f64, -0.02, 0.25),
                    nalgebra::Vector3::new(0.1 * i as f64, -0.2, 0.7),
                )
            })
            .collect();
        let mask = [[false; 16], [true; 16]].concat();
        for (i, p) in poses.iter().enumerate() {
            scene.add(i, &k, p, &mask, &mask);
        }
        let mesh = TriMeshData::cuboid([0.01, 0.01, 0.01]);
        scene
            .write(dir.path(), &k, &mesh, &Symmetry::None)
            .expect("write");
        let back = read_scene_gt(dir.path()).expect("read");
        // In frame order (the file's keys sort as strings: "10" before "2").
        assert_eq!(
            back.iter().map(|g| g.index).collect::<Vec<_>>(),
            (0..12).collect::<Vec<_>>()
        );
        for (g, p) in back.iter().zip(&poses) {
            assert_eq!(g.obj_id, 1);
            assert!((g.camera_from_part.to_homogeneous() - p.to_homogeneous()).norm() < 1e-9);
        }
    }

    #[test]
    fn bbox_of_a_block() {
        let mut m = vec![false; 20];
        m[6] = true; // (1, 1) in a 5-wide image
        m[13] = true; // (3, 2)
        assert_eq!(bbox(&m, 5), [1, 1, 3, 2]);
        assert_eq!(bbox(&[false; 4], 2), [-1, -1, 0, 0]);
    }
}
