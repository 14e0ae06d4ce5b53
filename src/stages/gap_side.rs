//! `simrig gap`'s side-by-side picture: where a dataset made by the repo's path-tracer script
//! carries the scene of each frame (`scene/{i}.json`), simrig draws the same scenes at the same
//! poses, and the two renderers' images stand in pairs — the path tracer's on the left.

use super::error::StageError;
use crate::assets::PartModel;
use crate::camera::reference::{ReferenceScene, objects};
use crate::camera::{GpuContext, Renderer, bounding_sphere};
use crate::dataset::pvnet::{read_camera_txt, read_pose_npy};
use crate::record::AtomicFile;
use std::path::{Path, PathBuf};

/// Frames shown.
const PAIRS: usize = 4;

/// Renders simrig's version of the first [`PAIRS`] frames of `dataset` and writes the pairs,
/// half size, as `out` (PNG). Returns `None` (nothing written) when the dataset has no
/// `scene/` folder.
pub fn side_by_side(
    part: &PartModel,
    dataset: &Path,
    out: &Path,
) -> Result<Option<PathBuf>, StageError> {
    if !dataset.join("scene").is_dir() {
        return Ok(None);
    }
    let input = |e: String| StageError::Input(format!("{}: {e}", dataset.display()));
    let first = image::open(dataset.join("rgb/0.jpg"))
        .or_else(|_| image::open(dataset.join("rgb/0.png")))
        .map_err(|e| input(format!("rgb/0: {e}")))?
        .to_rgb8();
    let (w, h) = first.dimensions();
    let k = read_camera_txt(&dataset.join("camera.txt"), w, h).map_err(|e| input(e.to_string()))?;
    let ctx = GpuContext::new().map_err(|e| input(e.to_string()))?;
    let mut r = Renderer::new(ctx, k).map_err(|e| input(e.to_string()))?;
    let mesh = r.add_part_mesh(&part.mesh);
    let sphere = bounding_sphere(&part.mesh);
    let (hw, hh) = (w / 2, h / 2);
    let mut sheet = image::RgbImage::new(2 * hw, PAIRS as u32 * hh);
    let mut shown = 0;
    for i in 0..PAIRS {
        let scene_path = dataset.join(format!("scene/{i}.json"));
        if !scene_path.is_file() {
            break;
        }
        let scene = ReferenceScene::load(&scene_path).map_err(StageError::Input)?;
        let pose = read_pose_npy(&dataset.join(format!("pose/pose{i}.npy")))
            .map_err(|e| input(e.to_string()))?;
        let theirs = image::open(dataset.join(format!("rgb/{i}.jpg")))
            .map_err(|e| input(format!("rgb/{i}.jpg: {e}")))?
            .to_rgb8();
        let drawn = scene.draw(sphere);
        let objs = objects(&mut r, mesh, &drawn);
        let f = r
            .render(&pose.inverse(), &objs, &drawn.setup)
            .map_err(|e| input(e.to_string()))?;
        let ours = image::RgbImage::from_raw(f.width, f.height, f.rgb).expect("frame size");
        let half = |im: &image::RgbImage| {
            image::imageops::resize(im, hw, hh, image::imageops::FilterType::Triangle)
        };
        let y = (i as u32 * hh) as i64;
        image::imageops::overlay(&mut sheet, &half(&theirs), 0, y);
        image::imageops::overlay(&mut sheet, &half(&ours), hw as i64, y);
        shown += 1;
    }
    if shown == 0 {
        return Ok(None);
    }
    let sheet = image::imageops::crop_imm(&sheet, 0, 0, 2 * hw, shown * hh).to_image();
    let mut png = Vec::new();
    sheet
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| input(e.to_string()))?;
    let path = AtomicFile::write_all(out, &png).map_err(|cause| StageError::Io {
        path: out.to_path_buf(),
        cause,
    })?;
    Ok(Some(path))
}
