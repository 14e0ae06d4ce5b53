//! The encoder threads of the dataset stage: each takes a rendered frame, composes it (a
//! background image behind the part, lens blur, sensor noise), encodes it and writes the
//! sample's files in the dataset's layout, then hands the frame's buffers back for reuse.

use super::StageError;
use crate::camera::Frame;
use crate::dataset::augment::{add_sensor_noise, gaussian_blur};
use crate::dataset::{bop, pvnet};
use crate::scenario::DatasetFormat;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, mpsc};

/// One rendered frame on its way to the disk.
pub(super) struct Job {
    pub index: usize,
    pub frame: Frame,
    pub label: Isometry3<f64>,
    pub noise_seed: u64,
    pub noise: f64,
    pub format: DatasetFormat,
    /// The part's unoccluded mask, when it differs from the visible one (BOP's `mask/`).
    pub full_mask: Option<Vec<u8>>,
    /// Gaussian blur σ in px (0: none).
    pub blur: f64,
    /// An image to composite behind everything the renderer left as background.
    pub background: Option<Arc<Vec<u8>>>,
}

/// The encoder threads, the queue that feeds them and the frames they hand back.
pub(super) struct Encoders {
    pub tx: mpsc::SyncSender<Job>,
    pub recycle: Mutex<mpsc::Receiver<Frame>>,
    workers: Vec<std::thread::JoinHandle<()>>,
    failed: Arc<Mutex<Option<StageError>>>,
    dir: PathBuf,
}

impl Encoders {
    /// Starts `n` threads writing into `dir`.
    pub fn start(dir: &Path, n: usize) -> Self {
        let (tx, rx) = mpsc::sync_channel::<Job>(4);
        let (recycle_tx, recycle) = mpsc::sync_channel::<Frame>(8);
        let rx = Arc::new(Mutex::new(rx));
        let failed: Arc<Mutex<Option<StageError>>> = Arc::new(Mutex::new(None));
        let workers = (0..n)
            .map(|_| {
                let (rx, dir) = (rx.clone(), dir.to_path_buf());
                let (failed, recycle_tx) = (failed.clone(), recycle_tx.clone());
                std::thread::spawn(move || encode_loop(&rx, &dir, &failed, &recycle_tx))
            })
            .collect();
        Self {
            tx,
            recycle: Mutex::new(recycle),
            workers,
            failed,
            dir: dir.to_path_buf(),
        }
    }

    /// A frame whose buffers can be reused, if one came back.
    pub fn reuse(&self) -> Option<Frame> {
        self.recycle.lock().ok().and_then(|r| r.try_recv().ok())
    }

    /// Waits for the queue to drain (the sender must be dropped first); the first error.
    pub fn join(self) -> Option<StageError> {
        let Self {
            tx,
            workers,
            failed,
            dir,
            ..
        } = self;
        drop(tx);
        for w in workers {
            // A panicking encoder leaves its sample unwritten, which the failure below names.
            if w.join().is_err() {
                return Some(StageError::Io {
                    path: dir,
                    cause: std::io::Error::other("an encoder thread panicked"),
                });
            }
        }
        failed.lock().ok().and_then(|mut f| f.take())
    }
}

fn encode_loop(
    rx: &Mutex<mpsc::Receiver<Job>>,
    dir: &Path,
    failed: &Mutex<Option<StageError>>,
    recycle: &mpsc::SyncSender<Frame>,
) {
    let mut scratch = Scratch::default();
    loop {
        let job = match rx.lock() {
            Ok(r) => r.recv(),
            Err(_) => return,
        };
        let Ok(job) = job else { return };
        match write_job(dir, job, &mut scratch) {
            // A full recycling queue drops the frame: it is only a buffer to reuse.
            Ok(frame) => drop(recycle.try_send(frame)),
            Err(e) => {
                if let Ok(mut f) = failed.lock() {
                    f.get_or_insert(e);
                }
            }
        }
    }
}

/// An encoder thread's reusable buffers.
#[derive(Default)]
struct Scratch {
    jpeg: crate::dataset::jpeg::JpegEncoder,
    jpg: Vec<u8>,
    mask: Vec<u8>,
}

/// The background image behind the part, then lens blur and sensor noise over the whole
/// picture (after the scene is composed, as in a camera).
fn compose(frame: &mut Frame, job_background: Option<&[u8]>, blur: f64, noise: f64, seed: u64) {
    if let Some(bg) = job_background {
        for (p, &id) in frame.ids.iter().enumerate() {
            if id == 0 {
                frame.rgb[p * 3..p * 3 + 3].copy_from_slice(&bg[p * 3..p * 3 + 3]);
            }
        }
    }
    if blur > 0.05 {
        gaussian_blur(
            &mut frame.rgb,
            frame.width as usize,
            frame.height as usize,
            blur,
        );
    }
    if noise > 0.0 {
        add_sensor_noise(&mut frame.rgb, noise, seed);
    }
}

fn write_png(path: &Path, data: &[u8], frame: &Frame) -> Result<(), StageError> {
    image::save_buffer(
        path,
        data,
        frame.width,
        frame.height,
        image::ExtendedColorType::L8,
    )
    .map_err(|e| StageError::Io {
        path: path.to_path_buf(),
        cause: std::io::Error::other(e),
    })
}

/// Composes, encodes and writes one image's files; returns the frame for its buffers.
fn write_job(dir: &Path, job: Job, scratch: &mut Scratch) -> Result<Frame, StageError> {
    let mut frame = job.frame;
    compose(
        &mut frame,
        job.background.as_deref().map(Vec::as_slice),
        job.blur,
        job.noise,
        job.noise_seed,
    );
    let (rgb_path, mask_path, third) = match job.format {
        DatasetFormat::Pvnet => pvnet::sample_paths(dir, job.index),
        DatasetFormat::Bop => bop::sample_paths(dir, job.index),
    };
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |cause| StageError::Io { path, cause }
    };
    scratch
        .jpeg
        .encode_rgb(&frame.rgb, frame.width, frame.height, 95, &mut scratch.jpg)
        .map_err(|e| io(&rgb_path)(std::io::Error::other(e)))?;
    std::fs::write(&rgb_path, &scratch.jpg).map_err(io(&rgb_path))?;
    let visible = &mut scratch.mask;
    frame.mask_into(1, visible);
    write_png(&mask_path, visible, &frame)?;
    match job.format {
        DatasetFormat::Pvnet => {
            let npy = pvnet::npy_f64(&[3, 4], &pvnet::pose_3x4(&job.label));
            std::fs::write(&third, npy).map_err(io(&third))?;
        }
        DatasetFormat::Bop => {
            let full = job.full_mask.as_ref().unwrap_or(visible);
            write_png(&third, full, &frame)?;
        }
    }
    Ok(frame)
}
