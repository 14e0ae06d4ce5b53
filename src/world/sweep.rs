//! Checking a planned motion before executing it: every moving link's collision shapes (the
//! ones rapier simulates) are placed along the planned joint path by the model's forward
//! kinematics and tested against the cell — table, tray and the part where the estimate puts it
//! — with parry's distance queries. The fingers are taken open all the way (the widest they
//! get), so a path that passes here does not hit the furniture with a closing hand either.

use super::World;
use crate::math::pose_from_iso;
use nalgebra::Isometry3;
use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::parry::query;
use rapier3d::prelude::*;

/// Clearance below which a link counts as touching an obstacle (m): the few millimetres the
/// joint controllers leave between plan and execution, and a finger not quite open. (At 1 mm a
/// finger planned 1 mm outside the tray wall landed on it.)
pub const SWEEP_MARGIN_M: f64 = 0.005;

/// The same for the part (m): the hand is meant to come close to it (the bushing's grasp
/// leaves 5 mm between the palm and its top).
pub const SWEEP_PART_MARGIN_M: f64 = 0.001;

/// The same for what the part rests on, the tray floor and the table top (m): fingers reach
/// down beside a small part, and a plan's height is held to a few tenths of a millimetre, where
/// a wall is passed sideways with the controllers' larger lateral error.
pub const SWEEP_FLOOR_MARGIN_M: f64 = 0.002;

/// The first predicted contact of a swept path.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedContact {
    /// Index of the path sample.
    pub sample: usize,
    /// The robot link.
    pub link: String,
    /// `table`, `tray` or `part`.
    pub obstacle: String,
    /// The clearance left (m; 0 when they overlap).
    pub clearance_m: f64,
}

/// A link's collision shapes with `link_from_shape`, by URDF link index.
type LinkShapes = Vec<(usize, Vec<(SharedShape, Isometry3<f64>)>)>;

/// One shape placed in the world, with its bounding box.
struct Placed {
    label: &'static str,
    /// The clearance below which a link counts as touching it.
    margin: Real,
    shape: SharedShape,
    pose: Pose,
    aabb: Aabb,
}

impl World {
    /// Sweeps the arm along `path` (arm joint positions per sample). The part, at
    /// `world_from_part`, is an obstacle for the samples before `part_until` (afterwards the
    /// hand holds it). Returns the first sample where a moving link comes within
    /// [`SWEEP_MARGIN_M`] of the tray's walls, [`SWEEP_FLOOR_MARGIN_M`] of the tray floor or
    /// the table, or [`SWEEP_PART_MARGIN_M`] of the part.
    /// At the samples in `actions` (where the gripper opens or closes) the fingers are also
    /// swept through their whole stroke against the furniture: a finger that straddles a wall
    /// open would close through it.
    pub fn sweep_path(
        &self,
        path: &[Vec<f64>],
        part_until: usize,
        actions: &[usize],
        world_from_part: &Isometry3<f64>,
    ) -> Option<PredictedContact> {
        let obstacles = self.sweep_obstacles(world_from_part);
        let links = self.moving_link_shapes();
        let model = &self.robot.model;
        let mut q_by_joint = vec![0.0; model.joints.len()];
        let fingers: Vec<_> = (self.robot.gripper.iter().zip(&self.robot.finger_axes))
            .map(|(d, a)| (d.model_joint, a.open, a.closed))
            .collect();
        let arm = self.robot.arm_model_joints();
        let mut poses = Vec::new();
        for (k, q) in path.iter().enumerate() {
            for (&j, &v) in arm.iter().zip(q) {
                q_by_joint[j] = v;
            }
            // Open, then (at a gripper action) 8 more steps of the stroke to closed.
            let strokes = if actions.contains(&k) { 9 } else { 1 };
            poses.clear();
            for s in 0..strokes {
                let f = s as f64 / 8.0;
                for &(j, open, closed) in &fingers {
                    q_by_joint[j] = open + f * (closed - open);
                }
                poses.push((s > 0, model.forward_kinematics(&q_by_joint)));
            }
            for (stroke, fk) in &poses {
                let with_part = k < part_until && !stroke;
                if let Some(c) = first_contact(model, self, fk, &links, &obstacles, with_part) {
                    return Some(PredictedContact { sample: k, ..c });
                }
            }
        }
        None
    }

    /// The table's, the tray's and the part's collision shapes in the world, the part at
    /// `world_from_part`.
    fn sweep_obstacles(&self, world_from_part: &Isometry3<f64>) -> Vec<Placed> {
        let mut out = Vec::new();
        let bodies = [
            ("table", Some(self.cell.table), None),
            ("tray", Some(self.cell.tray), None),
            ("part", self.cell.part, Some(pose_from_iso(world_from_part))),
        ];
        for (label, body, at) in bodies {
            let Some(rb) = body.and_then(|b| self.physics.bodies.get(b)) else {
                continue;
            };
            let body_pose = at.unwrap_or(*rb.position());
            for (i, &c) in rb.colliders().iter().enumerate() {
                let Some(col) = self.physics.colliders.get(c) else {
                    continue;
                };
                let local = col.position_wrt_parent().copied().unwrap_or_default();
                let pose = body_pose * local;
                let shape = col.shared_shape().clone();
                let aabb = shape.compute_aabb(&pose);
                // The tray's first box is its floor (`tray_boxes`).
                let (label, margin) = match (label, i) {
                    ("table", _) => ("table", SWEEP_FLOOR_MARGIN_M),
                    ("tray", 0) => ("tray floor", SWEEP_FLOOR_MARGIN_M),
                    ("part", _) => ("part", SWEEP_PART_MARGIN_M),
                    _ => (label, SWEEP_MARGIN_M),
                };
                out.push(Placed {
                    label,
                    margin: margin as Real,
                    shape,
                    pose,
                    aabb,
                });
            }
        }
        out
    }

    /// The collision shapes of every link that an arm or finger joint moves, with
    /// `link_from_shape` (a rapier body's frame is its URDF link's frame).
    fn moving_link_shapes(&self) -> LinkShapes {
        let model = &self.robot.model;
        let driven: Vec<usize> = self
            .robot
            .arm
            .iter()
            .chain(&self.robot.gripper)
            .map(|d| d.model_joint)
            .collect();
        let mut out = Vec::new();
        for (l, body) in self.robot.link_bodies.iter().enumerate() {
            let Some(rb) = body.and_then(|b| self.physics.bodies.get(b)) else {
                continue;
            };
            if !model
                .chain_to(l)
                .iter()
                .any(|j| driven.contains(j) || model.joints[*j].mimic.is_some())
            {
                continue;
            }
            let shapes: Vec<_> = rb
                .colliders()
                .iter()
                .filter_map(|&c| self.physics.colliders.get(c))
                .map(|col| {
                    let local = col.position_wrt_parent().copied().unwrap_or_default();
                    (
                        col.shared_shape().clone(),
                        crate::math::iso_from_pose(&local),
                    )
                })
                .collect();
            if !shapes.is_empty() {
                out.push((l, shapes));
            }
        }
        out
    }
}

/// The first obstacle that a link at forward kinematics `fk` comes too close to (the part only
/// `with_part`); `sample` is left 0.
fn first_contact(
    model: &crate::assets::RobotModel,
    world: &World,
    fk: &[Isometry3<f64>],
    links: &LinkShapes,
    obstacles: &[Placed],
    with_part: bool,
) -> Option<PredictedContact> {
    for (link, shapes) in links {
        let world_from_link = world.robot.world_from_base * fk[*link];
        for (shape, link_from_shape) in shapes {
            let pose = pose_from_iso(&(world_from_link * link_from_shape));
            let aabb = shape.compute_aabb(&pose).loosened(SWEEP_MARGIN_M as Real);
            for o in obstacles {
                let is_part = o.label == "part";
                if (is_part && !with_part) || !aabb.intersects(&o.aabb) {
                    continue;
                }
                // parry's `distance` (GJK) reports 0 for some pairs of a box and a VHACD piece
                // 10 mm apart, where its contact query gives the true gap: ask that one, for
                // contacts within the margin.
                let Ok(Some(c)) =
                    query::contact(&pose, shape.as_ref(), &o.pose, o.shape.as_ref(), o.margin)
                else {
                    continue;
                };
                if c.dist < o.margin {
                    return Some(PredictedContact {
                        sample: 0,
                        link: model.links[*link].clone(),
                        obstacle: o.label.into(),
                        clearance_m: c.dist.max(0.0) as f64,
                    });
                }
            }
        }
    }
    None
}
