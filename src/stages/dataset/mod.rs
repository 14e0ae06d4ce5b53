//! `simrig dataset`: render the synthetic pose dataset of the scenario's part (clean-pvnet or
//! BOP layout). What each frame shows is drawn by [`crate::dataset::scene`]; the renderer pool
//! ([`pool`]) renders while the encoder threads ([`encode`]) compose, encode and write the
//! previous frames. The dataset is written into a unique `.partial` folder and swapped in when
//! complete, so an interrupted run never leaves a dataset that looks finished.

mod encode;
mod pool;

use super::error::StageError;
use super::progress::progress_bar;
use crate::artefact::{
    Artefacts, DatasetManifest, ManifestIntrinsics, ManifestSampler, dataset_inputs_hash,
};
use crate::assets::PartModel;
use crate::camera::{Frame, Intrinsics};
use crate::dataset::bop::SceneAnnotations;
use crate::dataset::sampling::{ShellMode, ShellSampler};
use crate::dataset::scene::{Meta, ScenePlan};
use crate::dataset::{bop, pvnet};
use crate::scenario::{DatasetConfig, DatasetFormat, DatasetSampling, Scenario};
use encode::{Encoders, Job};
use nalgebra::Point3;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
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

/// The camera model from the scenario.
pub fn intrinsics(scenario: &Scenario) -> Result<Intrinsics, StageError> {
    let c = scenario.file.camera.as_ref().ok_or_else(|| {
        StageError::from(scenario.invalid(
            "camera",
            "missing: the dataset needs the camera's intrinsics",
        ))
    })?;
    Intrinsics::new(
        c.fx.get(),
        c.fy.get(),
        c.cx.get(),
        c.cy.get(),
        c.width,
        c.height,
    )
    .map_err(|m| StageError::from(scenario.invalid("camera", m)))
}

/// The cell camera's lens distortion from the scenario (none when absent or all zero), checked
/// to be invertible over the image.
pub fn distortion(scenario: &Scenario) -> Result<Option<crate::camera::Distortion>, StageError> {
    let Some(d) = scenario.file.camera.as_ref().and_then(|c| c.distortion) else {
        return Ok(None);
    };
    let d = crate::camera::Distortion::from_coefficients(d.map(|c| c.get()));
    if d.is_none() {
        return Ok(None);
    }
    d.check(&intrinsics(scenario)?)
        .map_err(|m| StageError::from(scenario.invalid("camera.distortion", m)))?;
    Ok(Some(d))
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
    annotations: SceneAnnotations,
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
            self.annotations
                .add(index, &self.k, &label, &full, &visible);
        }
        let full_mask = alone.map(|a| a.mask(1));
        let job = Job {
            index,
            frame,
            label,
            noise_seed,
            noise,
            format: self.format,
            full_mask,
            blur,
            background,
        };
        let sent = self.tx.send(job).is_ok();
        self.pb.inc(1);
        sent
    }
}

/// What the dataset is made from, read and checked before anything is written.
struct Inputs {
    cfg: DatasetConfig,
    k: Intrinsics,
    sampler: ShellSampler,
    part: PartModel,
    images: usize,
    format: DatasetFormat,
    out: PathBuf,
    backgrounds: Vec<Arc<Vec<u8>>>,
}

impl Inputs {
    fn read(scenario: &Scenario, opts: &DatasetOptions) -> Result<Self, StageError> {
        let f = &scenario.file;
        let cfg: DatasetConfig = f.dataset.clone().ok_or_else(|| {
            StageError::from(scenario.invalid(
                "dataset",
                "missing: add a `dataset:` section (images, radius, elevation)",
            ))
        })?;
        let k = intrinsics(scenario)?;
        let sampler = ShellSampler::new(
            cfg.radius.map(|r| r.get()),
            cfg.elevation,
            cfg.max_roll.get(),
            0.004,
            match cfg.sampling {
                DatasetSampling::PartSphere => ShellMode::PartSphere,
                DatasetSampling::Shell => ShellMode::Shell,
            },
        )
        .map_err(|m| StageError::from(scenario.invalid("dataset", m)))?;
        let part = crate::world::scenario_part(scenario)?;
        let out = match &opts.out {
            Some(o) => o.clone(),
            None => Artefacts::new(scenario, &opts.recordings_root)
                .rendered_dataset()
                .to_path_buf(),
        };
        if out.exists() && !out.is_dir() {
            return Err(StageError::Io {
                path: out.clone(),
                cause: std::io::Error::other(
                    "the output path is a file: expected a folder (or nothing)",
                ),
            });
        }
        // A bad background folder must not leave a dataset skeleton behind.
        let backgrounds = match &cfg.background_images {
            Some(d) => load_backgrounds(&scenario.resolve(d), k.width, k.height)?,
            None => Vec::new(),
        };
        Ok(Self {
            images: opts.images.unwrap_or(cfg.images),
            format: opts.format.unwrap_or(cfg.format),
            cfg,
            k,
            sampler,
            part,
            out,
            backgrounds,
        })
    }
}

/// A fresh `.partial` folder beside the output with the layout's folders.
fn make_partial(out: &Path, format: DatasetFormat) -> Result<PathBuf, StageError> {
    let partial = crate::record::atomic::unique_partial(out);
    let io = |cause| StageError::Io {
        path: partial.clone(),
        cause,
    };
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io)?;
    }
    let folders: &[&str] = match format {
        DatasetFormat::Pvnet => &pvnet::FOLDERS,
        DatasetFormat::Bop => &bop::FOLDERS,
    };
    for sub in folders {
        std::fs::create_dir_all(partial.join(sub)).map_err(io)?;
    }
    Ok(partial)
}

/// Renders the dataset.
pub fn dataset(scenario: &Scenario, opts: &DatasetOptions) -> Result<DatasetOutcome, StageError> {
    let start = std::time::Instant::now();
    let inputs = Inputs::read(scenario, opts)?;
    let partial = make_partial(&inputs.out, inputs.format)?;
    let rendered = render(scenario, opts, &inputs, &partial, start);
    let (adapter, setup_seconds, annotations) = match rendered {
        Ok(r) => r,
        Err(e) => {
            // Best effort: a partial folder left behind is unique and never read.
            drop(std::fs::remove_dir_all(&partial));
            return Err(e);
        }
    };
    let io = |cause| StageError::Io {
        path: partial.clone(),
        cause,
    };
    let (k, part) = (&inputs.k, &inputs.part);
    match inputs.format {
        DatasetFormat::Pvnet => pvnet::write_meta(&partial, k, &part.mesh).map_err(io)?,
        DatasetFormat::Bop => annotations
            .write(&partial, k, &part.mesh, &part.symmetry)
            .map_err(io)?,
    }
    manifest(scenario, &inputs, adapter.clone())
        .write(&partial)
        .map_err(io)?;
    // Swap in: the previous dataset (if any) is removed only once the new one is complete.
    crate::record::atomic::replace_dir(&partial, &inputs.out).map_err(|cause| StageError::Io {
        path: inputs.out.clone(),
        cause,
    })?;
    Ok(DatasetOutcome {
        dir: inputs.out,
        images: inputs.images,
        adapter,
        seconds: start.elapsed().as_secs_f64(),
        setup_seconds,
    })
}

/// Renders and writes every sample into `partial`: the adapter's name, the start-up time and
/// the BOP annotations.
fn render(
    scenario: &Scenario,
    opts: &DatasetOptions,
    inputs: &Inputs,
    partial: &Path,
    start: std::time::Instant,
) -> Result<(String, f64, SceneAnnotations), StageError> {
    // The environment's pre-filtering overlaps with the device's creation.
    crate::camera::prefetch_environment();
    let first = pool::new_renderer(inputs.k, &inputs.part)?;
    let adapter = first.0.adapter_name().to_string();
    let renderers = pool::renderer_count(&first.0);
    let setup_seconds = start.elapsed().as_secs_f64();
    // Two encoder threads take frames while the renderers work on the next ones.
    let encoders = Encoders::start(partial, 2);
    let pb = progress_bar(inputs.images as u64, "rendering", opts.progress);
    let sink = Mutex::new(Sink {
        format: inputs.format,
        k: inputs.k,
        annotations: SceneAnnotations::default(),
        tx: encoders.tx.clone(),
        pb: pb.clone(),
    });
    // What frame i shows: every random choice is drawn from the frame's own seeded stream.
    let plan = ScenePlan {
        seed: scenario.file.seed,
        sampler: &inputs.sampler,
        centre: Point3::new(0.0, 0.0, 0.017),
        part: &inputs.part,
        part_sphere: crate::camera::bounding_sphere(&inputs.part.mesh),
        cfg: &inputs.cfg,
        backgrounds: &inputs.backgrounds,
    };
    let emit = |frame: Frame, meta: Meta| -> bool {
        sink.lock()
            .map(|mut s| s.emit(frame, meta))
            .unwrap_or(false)
    };
    let reuse = || encoders.reuse();
    let pool = pool::Pool {
        plan: &plan,
        part: &inputs.part,
        k: inputs.k,
        images: inputs.images,
        renderers,
        format: inputs.format,
        interrupt: opts.interrupt.as_deref(),
        emit: &emit,
        reuse: &reuse,
        stop: AtomicBool::new(false),
    };
    let result = pool.render_all(&first);
    let annotations = match sink.into_inner() {
        Ok(s) => s.annotations,
        Err(_) => SceneAnnotations::default(),
    };
    let encoded = encoders.join();
    pb.finish_and_clear();
    result?;
    match encoded {
        Some(e) => Err(e),
        None => Ok((adapter, setup_seconds, annotations)),
    }
}

/// The dataset's manifest.
fn manifest(scenario: &Scenario, inputs: &Inputs, adapter: String) -> DatasetManifest {
    let (f, k, cfg, sampler) = (&scenario.file, &inputs.k, &inputs.cfg, &inputs.sampler);
    DatasetManifest {
        format: match inputs.format {
            DatasetFormat::Pvnet => "clean-pvnet custom",
            DatasetFormat::Bop => "bop",
        }
        .into(),
        simrig_version: crate::VERSION.into(),
        scenario: f.name.clone(),
        scenario_hash: scenario.hash.clone(),
        inputs_hash: dataset_inputs_hash(scenario, inputs.images, inputs.format),
        seed: f.seed,
        images: inputs.images,
        adapter,
        jpeg_encoder: crate::dataset::jpeg::encoder_name().into(),
        intrinsics: ManifestIntrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: k.width,
            height: k.height,
        },
        sampler: ManifestSampler {
            mode: "part_sphere".into(),
            radius: sampler.radius,
            elevation: sampler.elevation,
            max_roll: sampler.max_roll,
        },
        background: format!("{:?}", cfg.background).to_lowercase(),
        randomize: cfg.randomize,
        blur_px: cfg.blur_px.map(|b| b.get()),
        background_images: inputs.backgrounds.len(),
        symmetry: format!("{:?}", inputs.part.symmetry),
        pose: "camera_from_part, 3x4 [R|t], metres, canonicalised about the symmetry axis".into(),
    }
}
