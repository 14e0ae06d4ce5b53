//! The robot's hand as the grasp synthesis sees it — measured from the collision shapes the
//! physics simulates, fingers open and closed — and the grasps of a part that declares none.

use super::{World, WorldError};
use crate::assets::grasps::{GripperGeometry, SynthesisedGrasp, synthesise_grasps};
use crate::assets::{GraspFrame, PartModel};
use crate::math::pose_from_iso;
use nalgebra::Isometry3;
use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::prelude::*;

impl World {
    /// The gripper's pads, opening and palm in the tool frame, from the fingers' and the hand's
    /// collision shapes at the model's forward kinematics. An error says why the hand is not a
    /// parallel-jaw gripper closing along the tool's y axis.
    pub fn gripper_geometry(&self) -> Result<GripperGeometry, String> {
        let axes = &self.robot.finger_axes;
        if self.robot.gripper.is_empty() {
            return Err("the robot has no gripper (robot.gripper)".into());
        }
        let open = self.finger_boxes(&axes.iter().map(|a| a.full_open).collect::<Vec<_>>());
        let closed = self.finger_boxes(&axes.iter().map(|a| a.closed).collect::<Vec<_>>());
        let (plus_open, minus_open) = sides(&open)?;
        let (plus_closed, minus_closed) = sides(&closed)?;
        let gap = |plus: &Aabb, minus: &Aabb| (plus.mins.y - minus.maxs.y) as f64;
        let lo = |f: fn(&Aabb) -> f32| open.iter().map(f).fold(f32::NEG_INFINITY, f32::max);
        let hi = |f: fn(&Aabb) -> f32| open.iter().map(f).fold(f32::INFINITY, f32::min);
        let palm = self.palm_box();
        // The pads start below the palm's face.
        let palm_z = palm.map_or(lo(|b| b.mins.z) as f64, |p| p.maxs.z as f64);
        let g = GripperGeometry {
            opening_m: [
                gap(&plus_closed, &minus_closed).max(0.0),
                gap(&plus_open, &minus_open),
            ],
            pad_x_m: [lo(|b| b.mins.x) as f64, hi(|b| b.maxs.x) as f64],
            pad_z_m: [
                (lo(|b| b.mins.z) as f64).max(palm_z),
                hi(|b| b.maxs.z) as f64,
            ],
            palm_z_m: palm_z,
        };
        let centre = 0.5 * (plus_open.mins.y + minus_open.maxs.y) as f64;
        if !(g.opening_m[1] > g.opening_m[0] && g.pad_x_m[1] > g.pad_x_m[0])
            || g.pad_z_m[1] <= g.pad_z_m[0]
            || centre.abs() > 0.25 * g.opening_m[1]
        {
            return Err(format!(
                "the fingers are not two pads facing each other across the tool point \
                 (opening {:.1} to {:.1} mm, centred {:.1} mm off it)",
                g.opening_m[0] * 1e3,
                g.opening_m[1] * 1e3,
                centre * 1e3
            ));
        }
        Ok(g)
    }

    /// The gap between the pads the gripper opens to now (m).
    pub fn gripper_opening(&self) -> f64 {
        let q: Vec<f64> = self.robot.finger_axes.iter().map(|a| a.open).collect();
        self.pad_gap(&q)
    }

    /// The gap between the pads with the gripper joints at `positions` (m; NaN when the
    /// fingers are not on both sides of the tool).
    fn pad_gap(&self, positions: &[f64]) -> f64 {
        sides(&self.finger_boxes(positions)).map_or(f64::NAN, |(p, m)| (p.mins.y - m.maxs.y) as f64)
    }

    /// Opens the gripper from now on only as wide as `width_m` between the pads (at least;
    /// never wider than the scenario's `open_position`, never narrower than closed), so that a
    /// thin part's fingers stay clear of what is beside it. Found on the fingers' own collision
    /// shapes, so a linkage's non-linear stroke is honoured. Returns the opening set (m).
    pub fn limit_opening(&mut self, width_m: f64) -> f64 {
        let gap_at = |w: &World, t: f64| {
            let q: Vec<f64> = (w.robot.finger_axes.iter())
                .map(|a| a.closed + t * (a.full_open - a.closed))
                .collect();
            w.pad_gap(&q)
        };
        let full = gap_at(self, 1.0);
        let t = if !(width_m < full) {
            1.0
        } else {
            // The pads' gap grows with the stroke: the least stroke that leaves `width_m`.
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if gap_at(self, mid) >= width_m {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            hi
        };
        for a in &mut self.robot.finger_axes {
            a.open = a.closed + t * (a.full_open - a.closed);
        }
        gap_at(self, t)
    }

    /// Each finger link's collision shapes' bounding box in the tool frame, with the gripper
    /// joints at `positions` (mimic followers follow).
    fn finger_boxes(&self, positions: &[f64]) -> Vec<Aabb> {
        let model = &self.robot.model;
        let driven: Vec<usize> = self.robot.gripper.iter().map(|d| d.model_joint).collect();
        let moves_finger = |j: usize| {
            driven.contains(&j)
                || (model.joints[j].mimic.as_ref()).is_some_and(|m| driven.contains(&m.leader))
        };
        let mut q = vec![0.0; model.joints.len()];
        for (&j, &p) in driven.iter().zip(positions) {
            q[j] = p;
        }
        let fk = model.forward_kinematics(&q);
        let tcp_from_base = (fk[self.robot.ee_link] * self.robot.link_from_tcp).inverse();
        let mut out = Vec::new();
        for (l, body) in self.robot.link_bodies.iter().enumerate() {
            let Some(body) = *body else { continue };
            if !model.chain_to(l).iter().any(|&j| moves_finger(j)) {
                continue;
            }
            out.extend(self.body_box(body, &(tcp_from_base * fk[l])));
        }
        out
    }

    /// The bounding box, in the tool frame, of the body that carries the tool (the hand).
    fn palm_box(&self) -> Option<Aabb> {
        let tcp_from_body = (self.robot.body_from_ee * self.robot.link_from_tcp).inverse();
        self.body_box(self.robot.ee_body, &tcp_from_body)
    }

    /// The bounding box of a body's collision shapes with the body at `frame_from_body`.
    fn body_box(&self, body: RigidBodyHandle, frame_from_body: &Isometry3<f64>) -> Option<Aabb> {
        let rb = self.physics.bodies.get(body)?;
        let boxes = rb.colliders().iter().filter_map(|&c| {
            let col = self.physics.colliders.get(c)?;
            let local = col.position_wrt_parent().copied().unwrap_or_default();
            let pose = pose_from_iso(frame_from_body) * local;
            Some(col.shape().compute_aabb(&pose))
        });
        boxes.reduce(|a, b| a.merged(&b))
    }

    /// The part's grasps: its declared ones, else those synthesised for this world's gripper
    /// (best first). None found is an error that says what did not fit.
    pub(crate) fn resolve_grasps(&self, part: &mut PartModel) -> Result<(), WorldError> {
        if !part.grasps.is_empty() {
            return Ok(());
        }
        let config = |message: String| WorldError::Config {
            key: "part.model".into(),
            message: format!(
                "{}: no grasp_frames declared, and {message}; declare grasp_frames in part.yaml",
                part.mesh_path.display()
            ),
        };
        let g = self
            .gripper_geometry()
            .map_err(|m| config(format!("grasps cannot be synthesised: {m}")))?;
        let found = cached_grasps(part, &g);
        if found.is_empty() {
            return Err(config(format!(
                "no top-down grasp of the part ({:.1} mm across) fits the gripper (opening {:.1} to {:.1} mm, pads {:.1} mm long)",
                part.mesh.diameter() * 1e3,
                g.opening_m[0] * 1e3,
                g.opening_m[1] * 1e3,
                (g.pad_z_m[1] - g.pad_z_m[0]) * 1e3
            )));
        }
        part.grasps = (found.iter().enumerate())
            .map(|(i, s)| GraspFrame {
                name: format!("synthesised_{i}"),
                part_from_tcp: s.part_from_tcp,
                quality: Some(s.quality.clone()),
            })
            .collect();
        Ok(())
    }
}

/// `grasps.json`: the grasps the cell uses for its part (declared or synthesised, best first),
/// each as `part_from_tcp` (position in metres, quaternion x, y, z, w) with its quality, and the
/// gripper they were synthesised for.
pub fn grasps_document(part: &PartModel, gripper: Option<&GripperGeometry>) -> serde_json::Value {
    let synthesised = part.grasps.iter().any(|g| g.quality.is_some());
    let grasps: Vec<serde_json::Value> = (part.grasps.iter())
        .map(|g| {
            let (t, q) = (g.part_from_tcp.translation.vector, g.part_from_tcp.rotation);
            serde_json::json!({
                "name": g.name,
                "position": [t.x, t.y, t.z],
                "quaternion_xyzw": [q.i, q.j, q.k, q.w],
                "quality": g.quality,
            })
        })
        .collect();
    serde_json::json!({
        "format": "simrig-grasps-1",
        "part": part.name,
        "mesh_sha256": part.mesh.content_hash(),
        "source": if synthesised { "synthesised" } else { "declared" },
        "friction": part.friction,
        "symmetry": symmetry_json(&part.symmetry),
        "gripper": gripper,
        "grasps": grasps,
    })
}

/// The symmetry as part.yaml writes it.
fn symmetry_json(s: &crate::assets::Symmetry) -> serde_json::Value {
    use crate::assets::Symmetry;
    let v = |a: &nalgebra::Unit<nalgebra::Vector3<f64>>| [a.x, a.y, a.z];
    match s {
        Symmetry::None => serde_json::json!({"kind": "none"}),
        Symmetry::Continuous { axis } => serde_json::json!({"kind": "continuous", "axis": v(axis)}),
        Symmetry::Discrete { axis, order } => {
            serde_json::json!({"kind": "discrete", "axis": v(axis), "order": order})
        }
    }
}

/// The fingers on the +y and the −y side of the tool point, each as one box; an error when a
/// side has none.
fn sides(boxes: &[Aabb]) -> Result<(Aabb, Aabb), String> {
    let side = |plus: bool| {
        (boxes.iter())
            .filter(|b| (b.center().y > 0.0) == plus)
            .copied()
            .reduce(|a, b| a.merged(&b))
    };
    match (side(true), side(false)) {
        (Some(p), Some(m)) => Ok((p, m)),
        _ => Err("the fingers do not close along the tool's y axis (turn the tool with robot.tcp_offset's rpy)".into()),
    }
}

/// The synthesised grasps of a part for a gripper, computed once per mesh, friction, symmetry
/// and gripper in a process (every trial builds a new world with the same part).
fn cached_grasps(part: &PartModel, g: &GripperGeometry) -> Vec<SynthesisedGrasp> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static CACHE: OnceLock<Mutex<HashMap<String, Vec<SynthesisedGrasp>>>> = OnceLock::new();
    let key = format!(
        "{}|{:?}|{}|{g:?}",
        part.mesh.content_hash(),
        part.symmetry,
        part.friction
    );
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    let lock = || {
        cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    };
    if let Some(found) = lock().get(&key) {
        return found.clone();
    }
    let com = part
        .mesh
        .mass_properties(part.density)
        .map(|p| p.com)
        .unwrap_or_default();
    let t0 = std::time::Instant::now();
    let found = synthesise_grasps(&part.mesh, &com, &part.symmetry, part.friction, g);
    tracing::info!(
        "{}: {} grasps synthesised for the gripper in {:.0} ms (the best: {})",
        part.name,
        found.len(),
        t0.elapsed().as_secs_f64() * 1e3,
        found.first().map_or("none".into(), |b| format!(
            "{:.1} mm wide, tool point {:.1} mm up, score {:.2}",
            b.quality.width_m * 1e3,
            b.part_from_tcp.translation.vector.z * 1e3,
            b.quality.score
        ))
    );
    lock().insert(key, found.clone());
    found
}
