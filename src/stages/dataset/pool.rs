//! The renderer pool of the dataset stage: one renderer on a GPU; on a software rasteriser
//! (lavapipe), which runs each frame's vertex and binning stages on its queue's one thread, a
//! second renderer on a device of its own keeps both cores busy. Frame i goes to renderer
//! i mod n, and a frame depends on its index alone: the dataset is the same whatever n.

use super::StageError;
use crate::assets::{PartModel, TriMeshData};
use crate::camera::{CameraError, Frame, GpuContext, Intrinsics, PendingFrame, Renderer};
use crate::dataset::scene::{Meta, SceneMeshes, ScenePlan};
use crate::scenario::DatasetFormat;
use nalgebra::Isometry3;
use std::sync::atomic::{AtomicBool, Ordering};

/// A renderer with the dataset's meshes uploaded.
pub(super) type Worker = (Renderer, SceneMeshes);

/// A renderer on a device of its own, with the part, the table and the distractors.
pub(super) fn new_renderer(k: Intrinsics, part: &PartModel) -> Result<Worker, StageError> {
    let mut r = Renderer::new(GpuContext::new()?, k)?;
    let meshes = SceneMeshes {
        part: r.add_part_mesh(&part.mesh),
        table: r.add_mesh(&TriMeshData::cuboid([1.0, 1.0, 0.005])),
        distractors: [
            r.add_mesh(&TriMeshData::cuboid([0.012, 0.02, 0.008])),
            r.add_mesh(&TriMeshData::cuboid([0.006, 0.006, 0.02])),
        ],
    };
    Ok((r, meshes))
}

/// How many renderers to run beside the first.
pub(super) fn renderer_count(first: &Renderer) -> usize {
    if first.software() {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, 2)
    } else {
        1
    }
}

/// What every renderer of the pool shares.
pub(super) struct Pool<'a> {
    pub plan: &'a ScenePlan<'a>,
    pub part: &'a PartModel,
    pub k: Intrinsics,
    pub images: usize,
    pub renderers: usize,
    pub format: DatasetFormat,
    pub interrupt: Option<&'a AtomicBool>,
    /// Hands a finished frame on; false when the encoders have stopped.
    pub emit: &'a (dyn Fn(Frame, Meta) -> bool + Sync),
    /// A frame whose buffers can be reused.
    pub reuse: &'a (dyn Fn() -> Option<Frame> + Sync),
    /// Set when one renderer fails or the encoders stop: the others stop too.
    pub stop: AtomicBool,
}

impl Pool<'_> {
    /// Renders every frame: the first renderer on this thread, the others on their own; the
    /// first error (an interruption before any other).
    pub fn render_all(&self, first: &Worker) -> Result<(), StageError> {
        let panicked =
            || StageError::Camera(CameraError::Readback("a rendering thread panicked".into()));
        let mut results = std::thread::scope(|scope| {
            let others: Vec<_> = (1..self.renderers)
                .map(|t| {
                    scope.spawn(move || {
                        let w = new_renderer(self.k, self.part)?;
                        self.guarded(&w, t)
                    })
                })
                .collect();
            let mut results = vec![self.guarded(first, 0)];
            results.extend(
                others
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|_| Err(panicked()))),
            );
            results
        });
        results.sort_by_key(|r| !matches!(r, Err(StageError::Interrupted)));
        results.into_iter().find(|r| r.is_err()).unwrap_or(Ok(()))
    }

    /// [`Pool::share`], stopping the others on any failure (an interruption too).
    fn guarded(&self, w: &Worker, t: usize) -> Result<(), StageError> {
        let r = self.share(w, t);
        if r.is_err() {
            self.stop.store(true, Ordering::Relaxed);
        }
        r
    }

    fn emit(&self, frame: Frame, meta: Meta) -> bool {
        let sent = (self.emit)(frame, meta);
        if !sent {
            self.stop.store(true, Ordering::Relaxed);
        }
        sent
    }

    /// Renders frames t, t + n, t + 2n, ...: frame i is submitted before frame i − n is read
    /// back, so the device renders one while the CPU reads (and the encoders encode) the other.
    fn share(&self, (renderer, meshes): &Worker, t: usize) -> Result<(), StageError> {
        let mut in_flight: Option<(PendingFrame, Meta)> = None;
        for i in (t..self.images).step_by(self.renderers) {
            if self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Err(StageError::Interrupted);
            }
            if self.stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            let (world_from_camera, objects, setup, meta) = self.plan.frame(i, meshes);
            // Alone on a plain background, only the part's projected box (plus a margin)
            // needs reading back: everything else is the clear colour.
            let region = (objects.len() == 1)
                .then(|| part_region(&self.part.mesh, &world_from_camera.inverse(), &self.k))
                .flatten();
            let pending = renderer.submit_region(&world_from_camera, &objects, &setup, region)?;
            if let Some((p, m)) = in_flight.take()
                && !self.emit(renderer.finish_reusing(p, (self.reuse)())?, m)
            {
                return Ok(());
            }
            // BOP with distractors: the part's unoccluded mask needs a pass of its own.
            if self.format == DatasetFormat::Bop && objects.len() > 1 {
                let frame = renderer.finish_reusing(pending, (self.reuse)())?;
                let alone = renderer.render(&world_from_camera, &objects[..1], &setup)?;
                let meta = Meta {
                    alone: Some(alone),
                    ..meta
                };
                if !self.emit(frame, meta) {
                    return Ok(());
                }
                continue;
            }
            in_flight = Some((pending, meta));
        }
        if let Some((p, m)) = in_flight.take() {
            self.emit(renderer.finish(p)?, m);
        }
        Ok(())
    }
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
