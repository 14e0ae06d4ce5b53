//! `simrig dataset`: render the synthetic pose dataset of the scenario's part in the
//! clean-pvnet layout. Rendering runs on the GPU (or lavapipe) while worker threads encode the
//! previous frames; the dataset is written into `<out>.partial/` and renamed when complete, so
//! an interrupted run never leaves a dataset that looks finished.

use super::error::StageError;
use super::progress::progress_bar;
use crate::assets::{PartModel, TriMeshData};
use crate::camera::{CameraError, Frame, GpuContext, Intrinsics, Renderer};
use crate::dataset::augment::{add_sensor_noise, gaussian_blur};
use crate::dataset::sampling::{ShellMode, ShellSampler};
use crate::dataset::scene::{Meta, SceneMeshes, ScenePlan};
use crate::dataset::writer::{
    bop_camera, bop_gt, bop_gt_info, camera_txt, model_ply, npy_f64, pose_3x4, scaled,
};
use crate::scenario::{DatasetConfig, DatasetFormat, Scenario};
use nalgebra::{Isometry3, Point3};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};

/// Options of the dataset stage.
#[derive(Debug, Clone, Default)]
pub struct DatasetOptions {
    /// Number of images (overrides the scenario).
    pub images: Option<usize>,
    /// Output folder (overrides the scenario).
    pub out: Option<PathBuf>,
    /// Layout (overrides the scenario).
    pub format: Option<DatasetFormat>,
    /// Recordings root (the default output is `<root>/<name>/dataset`).
    pub recordings_root: PathBuf,
    /// Show a progress bar.
    pub progress: bool,
    /// Ctrl-C flag.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What a dataset run produced.
#[derive(Debug, Clone)]
pub struct DatasetOutcome {
    /// The dataset folder.
    pub dir: PathBuf,
    /// Images written.
    pub images: usize,
    /// The adapter that rendered them.
    pub adapter: String,
    /// Wall time (s).
    pub seconds: f64,
    /// Of which start-up (s): the device, the environment's pre-filtering, the meshes.
    pub setup_seconds: f64,
}

/// The hash of what a dataset is made from: the dataset and camera sections, the part files,
/// the seed and the simrig version (`simrig run` re-renders when it changes).
pub fn dataset_inputs_hash(scenario: &Scenario, images: usize, format: DatasetFormat) -> String {
    let f = &scenario.file;
    let part_yaml = scenario.resolve(&f.part.model);
    let part_bytes = std::fs::read(&part_yaml).unwrap_or_default();
    let mesh_bytes = PartModel::load(&part_yaml)
        .ok()
        .and_then(|p| std::fs::read(&p.mesh_path).ok())
        .unwrap_or_default();
    let v = serde_json::json!({
        "dataset": f.dataset, "camera": f.camera, "seed": f.seed, "images": images, "format": format!("{format:?}"), "version": crate::VERSION,
        "part_yaml": crate::math::sha256_hex(&part_bytes), "part_mesh": crate::math::sha256_hex(&mesh_bytes),
    });
    crate::math::sha256_hex(v.to_string().as_bytes())
}

/// The camera model from the scenario.
pub fn intrinsics(scenario: &Scenario) -> Result<Intrinsics, StageError> {
    let c = scenario.file.camera.as_ref().ok_or_else(|| {
        invalid(
            scenario,
            "camera",
            "missing: the dataset needs the camera's intrinsics",
        )
    })?;
    Intrinsics::new(
        c.fx.get(),
        c.fy.get(),
        c.cx.get(),
        c.cy.get(),
        c.width,
        c.height,
    )
    .map_err(|m| invalid(scenario, "camera", &m))
}

fn invalid(scenario: &Scenario, key: &str, message: &str) -> StageError {
    StageError::Scenario(crate::scenario::ScenarioError::Invalid {
        path: scenario.path.clone(),
        key: key.into(),
        message: message.into(),
    })
}

fn camera_err(e: CameraError) -> StageError {
    StageError::Camera(e)
}

struct Job {
    index: usize,
    frame: Frame,
    label: Isometry3<f64>,
    noise_seed: u64,
    noise: f64,
    format: DatasetFormat,
    /// The part's unoccluded mask, when it differs from the visible one (BOP's `mask/`).
    full_mask: Option<Vec<u8>>,
    /// Gaussian blur σ in px (0: none).
    blur: f64,
    /// An image to composite behind everything the renderer left as background.
    background: Option<Arc<Vec<u8>>>,
}

/// The image box [x, y, w, h] that holds the part's projection with a 3 px margin (None if any
/// vertex is behind the camera: then read the whole frame).
fn part_region(
    mesh: &TriMeshData,
    camera_from_part: &Isometry3<f64>,
    k: &Intrinsics,
) -> Option<[u32; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for v in &mesh.vertices {
        let (u, w) = k.project(&(camera_from_part * v))?;
        x0 = x0.min(u);
        y0 = y0.min(w);
        x1 = x1.max(u);
        y1 = y1.max(w);
    }
    let clamp = |v: f64, hi: u32| v.clamp(0.0, hi as f64) as u32;
    let (ax, ay) = (
        clamp((x0 - 3.0).floor(), k.width - 1),
        clamp((y0 - 3.0).floor(), k.height - 1),
    );
    let (bx, by) = (
        clamp((x1 + 4.0).ceil(), k.width),
        clamp((y1 + 4.0).ceil(), k.height),
    );
    (bx > ax && by > ay).then_some([ax, ay, bx - ax, by - ay])
}

/// Loads every JPEG/PNG of a folder, resized (cover, centre crop) to the frame size.
fn load_backgrounds(dir: &Path, width: u32, height: u32) -> Result<Vec<Arc<Vec<u8>>>, StageError> {
    let io = |source| StageError::Io {
        path: dir.to_path_buf(),
        cause: source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| {
            io(std::io::Error::new(
                e.kind(),
                format!("dataset.background_images: {e}: expected a folder of .jpg or .png images"),
            ))
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(io(std::io::Error::other(
            "dataset.background_images: no .jpg or .png images in this folder",
        )));
    }
    files
        .iter()
        .map(|f| {
            let img = image::open(f).map_err(|e| StageError::Io {
                path: f.clone(),
                cause: std::io::Error::other(format!("not a readable image: {e}")),
            })?;
            Ok(Arc::new(
                img.resize_to_fill(width, height, image::imageops::FilterType::Triangle)
                    .to_rgb8()
                    .into_raw(),
            ))
        })
        .collect()
}

/// Where finished frames go: the BOP annotations, then the encoder threads.
struct Sink {
    format: DatasetFormat,
    k: Intrinsics,
    scene_camera: serde_json::Map<String, serde_json::Value>,
    scene_gt: serde_json::Map<String, serde_json::Value>,
    scene_gt_info: serde_json::Map<String, serde_json::Value>,
    tx: mpsc::SyncSender<Job>,
    pb: indicatif::ProgressBar,
}

impl Sink {
    /// Annotates and hands a frame to the encoders; false when they have stopped.
    fn emit(&mut self, frame: Frame, meta: Meta) -> bool {
        let Meta {
            index,
            label,
            noise_seed,
            noise,
            blur,
            background,
            alone,
        } = meta;
        if self.format == DatasetFormat::Bop {
            let visible: Vec<bool> = frame.ids.iter().map(|&id| id == 1).collect();
            let full: Vec<bool> = alone
                .as_ref()
                .map(|a| a.ids.iter().map(|&id| id == 1).collect())
                .unwrap_or_else(|| visible.clone());
            let key = index.to_string();
            self.scene_camera.insert(key.clone(), bop_camera(&self.k));
            self.scene_gt
                .insert(key.clone(), serde_json::json!([bop_gt(&label, 1)]));
            self.scene_gt_info.insert(
                key,
                serde_json::json!([bop_gt_info(&full, &visible, self.k.width as usize)]),
            );
        }
        let full_mask = alone.map(|a| a.mask(1));
        let sent = self
            .tx
            .send(Job {
                index,
                frame,
                label,
                noise_seed,
                noise,
                format: self.format,
                full_mask,
                blur,
                background,
            })
            .is_ok();
        self.pb.inc(1);
        sent
    }
}

/// The BOP scene folder inside a dataset.
const BOP_SCENE: &str = "train_pbr/000000";

/// Renders the dataset.
pub fn dataset(scenario: &Scenario, opts: &DatasetOptions) -> Result<DatasetOutcome, StageError> {
    let start = std::time::Instant::now();
    let f = &scenario.file;
    let cfg: DatasetConfig = f.dataset.clone().ok_or_else(|| {
        invalid(
            scenario,
            "dataset",
            "missing: add a `dataset:` section (images, radius, elevation)",
        )
    })?;
    let k = intrinsics(scenario)?;
    let sampler = ShellSampler::new(
        cfg.radius.map(|r| r.get()),
        cfg.elevation,
        cfg.max_roll.get(),
        0.004,
        ShellMode::PartSphere,
    )
    .map_err(|m| invalid(scenario, "dataset", &m))?;
    let part = PartModel::load(&scenario.resolve(&f.part.model))
        .map_err(|e| StageError::World(crate::world::WorldError::Part(e)))?;
    let images = opts.images.unwrap_or(cfg.images);
    let out = match (&opts.out, &cfg.out) {
        (Some(o), _) => o.clone(),
        (None, Some(o)) => scenario.resolve(o),
        (None, None) => scenario
            .recordings_dir(&opts.recordings_root)
            .join("dataset"),
    };
    if out.exists() && !out.is_dir() {
        return Err(StageError::Io {
            path: out.clone(),
            cause: std::io::Error::other(
                "the output path is a file: expected a folder (or nothing)",
            ),
        });
    }
    // Inputs first: a bad background folder must not leave a dataset skeleton behind.
    let backgrounds = match &cfg.background_images {
        Some(d) => load_backgrounds(&scenario.resolve(d), k.width, k.height)?,
        None => Vec::new(),
    };
    let partial = crate::record::atomic::unique_partial(&out);
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| StageError::Io {
            path: p,
            cause: source,
        }
    };
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
    }
    let format = opts.format.unwrap_or(cfg.format);
    let subs: &[&str] = match format {
        DatasetFormat::Pvnet => &["rgb", "mask", "pose"],
        DatasetFormat::Bop => &[
            "train_pbr/000000/rgb",
            "train_pbr/000000/mask",
            "train_pbr/000000/mask_visib",
            "models",
        ],
    };
    for sub in subs {
        std::fs::create_dir_all(partial.join(sub)).map_err(io(&partial))?;
    }

    // The environment's pre-filtering overlaps with the device's creation.
    crate::camera::prefetch_environment();
    let new_renderer = || -> Result<(Renderer, SceneMeshes), StageError> {
        let mut r = Renderer::new(GpuContext::new().map_err(camera_err)?, k).map_err(camera_err)?;
        let meshes = SceneMeshes {
            part: r.add_mesh(&part.mesh),
            table: r.add_mesh(&TriMeshData::cuboid([0.5, 0.5, 0.005])),
            distractors: [
                r.add_mesh(&TriMeshData::cuboid([0.012, 0.02, 0.008])),
                r.add_mesh(&TriMeshData::cuboid([0.006, 0.006, 0.02])),
            ],
        };
        Ok((r, meshes))
    };
    let first = new_renderer()?;
    let adapter = first.0.adapter_name().to_string();
    // One renderer suffices on a GPU. A software rasteriser (lavapipe) runs each frame's
    // vertex and binning stages on its queue's one thread, so a second renderer on a device
    // of its own keeps both cores busy. Frame i goes to renderer i mod n, and a frame depends
    // on its index alone: the dataset is the same whatever n.
    let renderers = if first.0.software() {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, 2)
    } else {
        1
    };
    let setup_seconds = start.elapsed().as_secs_f64();

    // Encoders: two threads take frames while the renderers work on the next ones, and hand
    // the frames' buffers back for reuse.
    let (tx, rx) = mpsc::sync_channel::<Job>(4);
    let (recycle_tx, recycle) = mpsc::sync_channel::<Frame>(8);
    let recycle = Mutex::new(recycle);
    let rx = Arc::new(Mutex::new(rx));
    let failed: Arc<Mutex<Option<StageError>>> = Arc::new(Mutex::new(None));
    let workers: Vec<_> = (0..2)
        .map(|_| {
            let rx = rx.clone();
            let dir = partial.clone();
            let failed = failed.clone();
            let recycle_tx = recycle_tx.clone();
            std::thread::spawn(move || {
                let mut scratch = Scratch::default();
                loop {
                    let job = match rx.lock() {
                        Ok(r) => r.recv(),
                        Err(_) => return,
                    };
                    let Ok(job) = job else { return };
                    match write_job(&dir, job, &mut scratch) {
                        Ok(frame) => {
                            let _ = recycle_tx.try_send(frame);
                        }
                        Err(e) => {
                            if let Ok(mut f) = failed.lock() {
                                f.get_or_insert(e);
                            }
                        }
                    }
                }
            })
        })
        .collect();

    let pb = progress_bar(images as u64, "rendering", opts.progress);
    let sink = Mutex::new(Sink {
        format,
        k,
        scene_camera: serde_json::Map::new(),
        scene_gt: serde_json::Map::new(),
        scene_gt_info: serde_json::Map::new(),
        tx,
        pb: pb.clone(),
    });
    let centre = Point3::new(0.0, 0.0, 0.017);
    // What frame i shows: every random choice is drawn from the frame's own seeded stream.
    let plan = ScenePlan {
        seed: f.seed,
        sampler: &sampler,
        centre,
        part: &part,
        cfg: &cfg,
        backgrounds: &backgrounds,
    };
    let scene = |i: usize, meshes: &SceneMeshes| plan.frame(i, meshes);
    // Stops the other renderers when one fails or the encoders have stopped.
    let stop = AtomicBool::new(false);
    let emit = |frame: Frame, meta: Meta| -> bool {
        let sent = sink
            .lock()
            .map(|mut s| s.emit(frame, meta))
            .unwrap_or(false);
        if !sent {
            stop.store(true, Ordering::Relaxed);
        }
        sent
    };
    let reuse = || recycle.lock().ok().and_then(|r| r.try_recv().ok());
    // Renders frames t, t + n, t + 2n, ...: frame i is submitted before frame i − n is read
    // back, so the device renders one while the CPU reads (and the encoders encode) the other.
    let render_share =
        |renderer: &Renderer, meshes: &SceneMeshes, t: usize| -> Result<(), StageError> {
            let mut in_flight: Option<(crate::camera::PendingFrame, Meta)> = None;
            for i in (t..images).step_by(renderers) {
                if opts
                    .interrupt
                    .as_ref()
                    .is_some_and(|f| f.load(Ordering::Relaxed))
                {
                    return Err(StageError::Interrupted);
                }
                if stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                let (world_from_camera, objects, setup, meta) = scene(i, meshes);
                // Alone on a plain background, only the part's projected box (plus a margin)
                // needs reading back: everything else is the clear colour.
                let region = (objects.len() == 1)
                    .then(|| part_region(&part.mesh, &world_from_camera.inverse(), &k))
                    .flatten();
                let pending = renderer
                    .submit_region(&world_from_camera, &objects, &setup, region)
                    .map_err(camera_err)?;
                if let Some((p, m)) = in_flight.take()
                    && !emit(renderer.finish_reusing(p, reuse()).map_err(camera_err)?, m)
                {
                    return Ok(());
                }
                // BOP with distractors: the part's unoccluded mask needs a pass of its own.
                if format == DatasetFormat::Bop && objects.len() > 1 {
                    let frame = renderer
                        .finish_reusing(pending, reuse())
                        .map_err(camera_err)?;
                    let alone = renderer
                        .render(&world_from_camera, &objects[..1], &setup)
                        .map_err(camera_err)?;
                    if !emit(
                        frame,
                        Meta {
                            alone: Some(alone),
                            ..meta
                        },
                    ) {
                        return Ok(());
                    }
                    continue;
                }
                in_flight = Some((pending, meta));
            }
            if let Some((p, m)) = in_flight.take() {
                emit(renderer.finish(p).map_err(camera_err)?, m);
            }
            Ok(())
        };
    // Any failure (an interruption too) stops the other renderers.
    let guarded = |renderer: &Renderer, meshes: &SceneMeshes, t: usize| {
        let r = render_share(renderer, meshes, t);
        if r.is_err() {
            stop.store(true, Ordering::Relaxed);
        }
        r
    };
    let panicked = || camera_err(CameraError::Readback("a rendering thread panicked".into()));
    let mut results = std::thread::scope(|scope| {
        let others: Vec<_> = (1..renderers)
            .map(|t| {
                let (new_renderer, guarded) = (&new_renderer, &guarded);
                scope.spawn(move || {
                    let (r, meshes) = new_renderer()?;
                    guarded(&r, &meshes, t)
                })
            })
            .collect();
        let mut results = vec![guarded(&first.0, &first.1, 0)];
        results.extend(
            others
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(panicked()))),
        );
        results
    });
    // An interruption or a failure anywhere; an interruption is reported as such.
    results.sort_by_key(|r| !matches!(r, Err(StageError::Interrupted)));
    let mut result = results.into_iter().find(|r| r.is_err()).unwrap_or(Ok(()));
    let Sink {
        tx,
        scene_camera,
        scene_gt,
        scene_gt_info,
        ..
    } = sink.into_inner().map_err(|_| panicked())?;
    drop(tx);
    for w in workers {
        let _ = w.join();
    }
    pb.finish_and_clear();
    if let Some(e) = failed.lock().ok().and_then(|mut f| f.take()) {
        result = Err(e);
    }
    if let Err(e) = result {
        let _ = std::fs::remove_dir_all(&partial);
        return Err(e);
    }
    let json = |v: &serde_json::Value| serde_json::to_vec_pretty(v).unwrap_or_default();
    match format {
        DatasetFormat::Pvnet => {
            std::fs::write(partial.join("camera.txt"), camera_txt(&k)).map_err(io(&partial))?;
            std::fs::write(partial.join("model.ply"), model_ply(&part.mesh))
                .map_err(io(&partial))?;
            std::fs::write(
                partial.join("diameter.txt"),
                format!("{:.9}\n", part.mesh.diameter()),
            )
            .map_err(io(&partial))?;
        }
        DatasetFormat::Bop => {
            let scene = partial.join(BOP_SCENE);
            std::fs::write(scene.join("scene_camera.json"), json(&scene_camera.into()))
                .map_err(io(&scene))?;
            std::fs::write(scene.join("scene_gt.json"), json(&scene_gt.into()))
                .map_err(io(&scene))?;
            std::fs::write(
                scene.join("scene_gt_info.json"),
                json(&scene_gt_info.into()),
            )
            .map_err(io(&scene))?;
            let cam = serde_json::json!({"cx": k.cx, "cy": k.cy, "depth_scale": 1.0, "fx": k.fx, "fy": k.fy, "height": k.height, "width": k.width});
            std::fs::write(partial.join("camera.json"), json(&cam)).map_err(io(&partial))?;
            let mm = scaled(&part.mesh, 1000.0);
            std::fs::write(partial.join("models/obj_000001.ply"), model_ply(&mm))
                .map_err(io(&partial))?;
            let (lo, hi) = mm.vertices.iter().fold(
                ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(lo, hi), p| {
                    (
                        [lo[0].min(p.x), lo[1].min(p.y), lo[2].min(p.z)],
                        [hi[0].max(p.x), hi[1].max(p.y), hi[2].max(p.z)],
                    )
                },
            );
            let mut info = serde_json::json!({"diameter": mm.diameter(), "min_x": lo[0], "min_y": lo[1], "min_z": lo[2], "size_x": hi[0] - lo[0], "size_y": hi[1] - lo[1], "size_z": hi[2] - lo[2]});
            if let crate::assets::Symmetry::Continuous { axis } = part.symmetry {
                info["symmetries_continuous"] = serde_json::json!([{"axis": [axis.x, axis.y, axis.z], "offset": [0.0, 0.0, 0.0]}]);
            }
            std::fs::write(
                partial.join("models/models_info.json"),
                json(&serde_json::json!({"1": info})),
            )
            .map_err(io(&partial))?;
        }
    }
    let manifest = serde_json::json!({
        "format": match format { DatasetFormat::Pvnet => "clean-pvnet custom", DatasetFormat::Bop => "bop" },
        "simrig_version": crate::VERSION,
        "scenario": f.name,
        "scenario_hash": scenario.hash,
        "inputs_hash": dataset_inputs_hash(scenario, images, format),
        "seed": f.seed,
        "images": images,
        "adapter": adapter,
        "jpeg_encoder": crate::dataset::jpeg::encoder_name(),
        "intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height},
        "sampler": {"mode": "part_sphere", "radius": sampler.radius, "elevation": sampler.elevation, "max_roll": sampler.max_roll},
        "background": format!("{:?}", cfg.background).to_lowercase(),
        "randomize": cfg.randomize,
        "blur_px": cfg.blur_px.map(|b| b.get()),
        "background_images": backgrounds.len(),
        "symmetry": format!("{:?}", part.symmetry),
        "pose": "camera_from_part, 3x4 [R|t], metres, canonicalised about the symmetry axis",
    });
    std::fs::write(
        partial.join("manifest.json"),
        serde_json::to_vec_pretty(&manifest).map_err(|e| StageError::Io {
            path: partial.join("manifest.json"),
            cause: e.into(),
        })?,
    )
    .map_err(io(&partial))?;
    // Swap in: the previous dataset (if any) is removed only once the new one is complete.
    crate::record::atomic::replace_dir(&partial, &out).map_err(io(&out))?;
    Ok(DatasetOutcome {
        dir: out,
        images,
        adapter,
        seconds: start.elapsed().as_secs_f64(),
        setup_seconds,
    })
}

/// An encoder thread's reusable buffers.
#[derive(Default)]
struct Scratch {
    jpeg: crate::dataset::jpeg::JpegEncoder,
    jpg: Vec<u8>,
    mask: Vec<u8>,
}

/// Composes, encodes and writes one image's files; returns the frame for its buffers.
fn write_job(dir: &Path, job: Job, scratch: &mut Scratch) -> Result<Frame, StageError> {
    let Job {
        index,
        mut frame,
        label,
        noise_seed,
        noise,
        format,
        full_mask,
        blur,
        background,
    } = job;
    if let Some(bg) = background {
        for (p, &id) in frame.ids.iter().enumerate() {
            if id == 0 {
                frame.rgb[p * 3..p * 3 + 3].copy_from_slice(&bg[p * 3..p * 3 + 3]);
            }
        }
    }
    // Lens blur and sensor noise act on the whole picture, after the scene is composed.
    if blur > 0.05 {
        gaussian_blur(
            &mut frame.rgb,
            frame.width as usize,
            frame.height as usize,
            blur,
        );
    }
    if noise > 0.0 {
        add_sensor_noise(&mut frame.rgb, noise, noise_seed);
    }
    let io = |p: PathBuf| {
        move |e: image::ImageError| StageError::Io {
            path: p,
            cause: std::io::Error::other(e),
        }
    };
    let (rgb_path, mask_path) = match format {
        DatasetFormat::Pvnet => (
            dir.join("rgb").join(format!("{index}.jpg")),
            dir.join("mask").join(format!("{index}.png")),
        ),
        DatasetFormat::Bop => (
            dir.join(BOP_SCENE).join(format!("rgb/{index:06}.jpg")),
            dir.join(BOP_SCENE)
                .join(format!("mask_visib/{index:06}_000000.png")),
        ),
    };
    let jpg = &mut scratch.jpg;
    scratch
        .jpeg
        .encode_rgb(&frame.rgb, frame.width, frame.height, 95, jpg)
        .map_err(|e| StageError::Io {
            path: rgb_path.clone(),
            cause: std::io::Error::other(e),
        })?;
    std::fs::write(&rgb_path, &jpg).map_err(|source| StageError::Io {
        path: rgb_path.clone(),
        cause: source,
    })?;
    let visible = &mut scratch.mask;
    frame.mask_into(1, visible);
    image::save_buffer(
        &mask_path,
        visible,
        frame.width,
        frame.height,
        image::ExtendedColorType::L8,
    )
    .map_err(io(mask_path.clone()))?;
    match format {
        DatasetFormat::Pvnet => {
            let pose_path = dir.join("pose").join(format!("pose{index}.npy"));
            std::fs::write(&pose_path, npy_f64(&[3, 4], &pose_3x4(&label))).map_err(|source| {
                StageError::Io {
                    path: pose_path,
                    cause: source,
                }
            })?;
        }
        DatasetFormat::Bop => {
            let full_path = dir
                .join(BOP_SCENE)
                .join(format!("mask/{index:06}_000000.png"));
            let full = full_mask.as_ref().unwrap_or(visible);
            image::save_buffer(
                &full_path,
                full,
                frame.width,
                frame.height,
                image::ExtendedColorType::L8,
            )
            .map_err(io(full_path.clone()))?;
        }
    }
    Ok(frame)
}
