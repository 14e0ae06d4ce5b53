//! The teaching script: waypoints resolved into the world, a minimum-jerk hand path between them,
//! waiting for the tool to arrive, gripper presses, dwell times and sub-task markers.

use super::hand::{HandWrench, hand_wrench};
use crate::math::minimum_jerk;
use crate::scenario::{GripperAction, TeachingConfig, Waypoint, WaypointFrame};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

/// A waypoint in the world frame.
#[derive(Debug, Clone)]
pub struct ResolvedWaypoint {
    /// The scenario waypoint.
    pub spec: Waypoint,
    /// `world_from_tcp` target.
    pub pose: Isometry3<f64>,
}

/// The yaw a top-down grasp turns the tool by: the direction of its y axis (the fingers'
/// opening axis) in the part's xy plane, taken modulo π (two parallel fingers are the same
/// either way round), so `rpy: [π, 0, 0]` and `[0, π, 0]` are both yaw 0.
pub fn grasp_yaw_offset(part_from_tcp: &Isometry3<f64>) -> f64 {
    let y = part_from_tcp.rotation * Vector3::y();
    let a = y.y.atan2(y.x) - std::f64::consts::FRAC_PI_2;
    let half = std::f64::consts::PI;
    let wrapped = (a + half / 2.0).rem_euclid(half) - half / 2.0;
    // Round off the last ulp so that a grasp of exactly yaw 0 resolves exactly like `part`.
    if wrapped.abs() < 1e-12 { 0.0 } else { wrapped }
}

/// Puts each waypoint in the world: frame origin + position, tool pointing down (`Ry(π)`),
/// yawed by the frame's yaw plus the waypoint's. `part_from_grasp` is the part's grasp (for
/// `grasp` and `place_grasp` waypoints).
pub fn resolve_waypoints(
    waypoints: &[Waypoint],
    world_from_part: &Isometry3<f64>,
    world_from_place: &Isometry3<f64>,
    part_from_grasp: &Isometry3<f64>,
) -> Vec<ResolvedWaypoint> {
    let at_grasp = |world_from_frame: &Isometry3<f64>| {
        let point = world_from_frame * nalgebra::Point3::from(part_from_grasp.translation.vector);
        let yaw = world_from_frame.rotation.euler_angles().2 + grasp_yaw_offset(part_from_grasp);
        (point, yaw)
    };
    waypoints
        .iter()
        .map(|w| {
            let frame = match w.frame {
                WaypointFrame::Part => *world_from_part,
                WaypointFrame::Place => *world_from_place,
                WaypointFrame::World => Isometry3::identity(),
                WaypointFrame::Grasp | WaypointFrame::PlaceGrasp => {
                    let on = if w.frame == WaypointFrame::Grasp {
                        world_from_part
                    } else {
                        world_from_place
                    };
                    let (point, yaw) = at_grasp(on);
                    let p = point + Vector3::from(w.position);
                    let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw + w.yaw)
                        * UnitQuaternion::from_euler_angles(0.0, std::f64::consts::PI, 0.0);
                    return ResolvedWaypoint {
                        spec: w.clone(),
                        pose: Isometry3::from_parts(Translation3::from(p.coords), rot),
                    };
                }
            };
            // Only the frame's position and yaw matter: the tool always points down, turned by
            // π about y (its x flips, its y — the fingers' opening axis — keeps the frame's y).
            let yaw_frame = frame.rotation.euler_angles().2;
            let p = frame * nalgebra::Point3::from(Vector3::from(w.position));
            let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_frame + w.yaw)
                * UnitQuaternion::from_euler_angles(0.0, std::f64::consts::PI, 0.0);
            ResolvedWaypoint {
                spec: w.clone(),
                pose: Isometry3::from_parts(Translation3::from(p.coords), rot),
            }
        })
        .collect()
}

/// A sub-task boundary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MarkerEvent {
    /// Sub-task name.
    pub subtask: String,
    /// `true` at the start, `false` at the end.
    pub begin: bool,
}

/// What the human does this step.
#[derive(Debug, Clone)]
pub struct HumanAction {
    /// The wrench on the tool.
    pub wrench: HandWrench,
    /// The hand's target pose (for recordings).
    pub hand: Isometry3<f64>,
    /// A gripper button pressed this step.
    pub press: Option<GripperAction>,
    /// Sub-task boundaries crossed this step.
    pub markers: Vec<MarkerEvent>,
    /// Index of the waypoint the hand is working on.
    pub waypoint: usize,
    /// The script is finished.
    pub done: bool,
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    /// Initial rest before the first motion.
    Start { until: f64 },
    /// Moving the hand from `from` to the waypoint.
    Moving { t0: f64 },
    /// Hand at the waypoint, waiting for the tool to arrive.
    Arriving { since: f64 },
    /// Holding still after arrival (and after a button press).
    Dwelling { until: f64 },
    /// Final rest.
    Finished { until: f64 },
}

/// The scripted human.
pub struct ScriptedHuman<R: Rng> {
    cfg: TeachingConfig,
    waypoints: Vec<ResolvedWaypoint>,
    index: usize,
    phase: Phase,
    from: Isometry3<f64>,
    tremor: Vector3<f64>,
    tremor_a: f64,
    rng: R,
    current_subtask: Option<String>,
    arrival_errors: Vec<f64>,
}

impl<R: Rng> ScriptedHuman<R> {
    /// A human who starts with the hand on the tool at `start`.
    pub fn new(
        cfg: TeachingConfig,
        waypoints: Vec<ResolvedWaypoint>,
        start: Isometry3<f64>,
        dt: f64,
        rng: R,
    ) -> Self {
        let tremor_a = (-2.0 * std::f64::consts::PI * cfg.tremor.frequency_hz.get() * dt).exp();
        let until = cfg.settle_time.get();
        Self {
            cfg,
            waypoints,
            index: 0,
            phase: Phase::Start { until },
            from: start,
            tremor: Vector3::zeros(),
            tremor_a,
            rng,
            current_subtask: None,
            arrival_errors: Vec::new(),
        }
    }

    /// Distance between tool and waypoint when the human accepted each arrival (m).
    pub fn arrival_errors(&self) -> &[f64] {
        &self.arrival_errors
    }

    /// The resolved waypoints.
    pub fn waypoints(&self) -> &[ResolvedWaypoint] {
        &self.waypoints
    }

    fn hand_target(&self, t: f64) -> (Isometry3<f64>, Vector3<f64>) {
        let Some(wp) = self.waypoints.get(self.index) else {
            return (self.from, Vector3::zeros());
        };
        match self.phase {
            Phase::Start { .. } => (self.from, Vector3::zeros()),
            Phase::Moving { t0 } => {
                let (s, ds) = minimum_jerk(t - t0, wp.spec.duration.get());
                let dp = wp.pose.translation.vector - self.from.translation.vector;
                let p = self.from.translation.vector + s * dp;
                let r = self.from.rotation.slerp(&wp.pose.rotation, s);
                (Isometry3::from_parts(Translation3::from(p), r), ds * dp)
            }
            _ => (wp.pose, Vector3::zeros()),
        }
    }

    /// Advances the script to time `t` given the tool's state, and returns the human's action.
    /// `gripper_settled` tells whether the fingers have stopped moving.
    pub fn update(
        &mut self,
        t: f64,
        tool: &Isometry3<f64>,
        tool_vel: &Vector3<f64>,
        tool_angvel: &Vector3<f64>,
        gripper_settled: bool,
    ) -> HumanAction {
        let mut markers = Vec::new();
        let mut press = None;
        // Advance the state machine (several transitions may happen in one step).
        loop {
            match self.phase {
                Phase::Start { until } if t >= until => {
                    self.begin_motion(t, tool, &mut markers);
                }
                Phase::Moving { t0 } => {
                    let wp = &self.waypoints[self.index];
                    if t - t0 >= wp.spec.duration.get() {
                        self.phase = Phase::Arriving { since: t };
                        continue;
                    }
                    break;
                }
                Phase::Arriving { since } => {
                    let wp = &self.waypoints[self.index];
                    let err = (wp.pose.translation.vector - tool.translation.vector).norm();
                    let arrived = err < self.cfg.hand.tolerance.get() && tool_vel.norm() < 0.02;
                    if arrived || t - since >= self.cfg.hand.max_wait.get() {
                        self.arrival_errors.push(err);
                        press = wp.spec.gripper;
                        self.phase = Phase::Dwelling {
                            until: t + wp.spec.dwell.get(),
                        };
                    }
                    break;
                }
                Phase::Dwelling { until } => {
                    let waiting_for_fingers =
                        self.waypoints[self.index].spec.gripper.is_some() && !gripper_settled;
                    if t >= until
                        && !waiting_for_fingers
                        && self.next_waypoint(t, tool, &mut markers)
                    {
                        continue;
                    }
                    break;
                }
                _ => break,
            }
        }
        let done = matches!(self.phase, Phase::Finished { until } if t >= until);
        let (mut hand, hand_vel) = self.hand_target(t);
        if let Some(tremor) = self.tremor_step() {
            hand.translation.vector += tremor;
        }
        let wrench = hand_wrench(
            &self.cfg.hand,
            &hand,
            &hand_vel,
            tool,
            tool_vel,
            tool_angvel,
        );
        HumanAction {
            wrench,
            hand,
            press,
            markers,
            waypoint: self.index,
            done,
        }
    }

    /// Band-limited tremor: AR(1) noise with stationary RMS = amplitude per axis; the offset
    /// to add to the hand's target this step (None without tremor).
    fn tremor_step(&mut self) -> Option<Vector3<f64>> {
        let amp = self.cfg.tremor.amplitude.get();
        if amp > 0.0 {
            let a = self.tremor_a;
            let k = (1.0 - a * a).sqrt() * amp;
            for i in 0..3 {
                let n: f64 = self.rng.sample(StandardNormal);
                self.tremor[i] = a * self.tremor[i] + k * n;
            }
            Some(self.tremor)
        } else {
            None
        }
    }

    /// After a dwell: starts the motion to the next waypoint (true), or ends the last sub-task
    /// and lets the part settle (false).
    fn next_waypoint(
        &mut self,
        t: f64,
        tool: &Isometry3<f64>,
        markers: &mut Vec<MarkerEvent>,
    ) -> bool {
        self.index += 1;
        if self.index < self.waypoints.len() {
            self.begin_motion(t, tool, markers);
            return true;
        }
        if let Some(s) = self.current_subtask.take() {
            markers.push(MarkerEvent {
                subtask: s,
                begin: false,
            });
        }
        self.index = self.waypoints.len() - 1;
        self.phase = Phase::Finished {
            until: t + self.cfg.settle_time.get(),
        };
        false
    }

    fn begin_motion(&mut self, t: f64, tool: &Isometry3<f64>, markers: &mut Vec<MarkerEvent>) {
        // The hand starts from where the previous waypoint's target was (or the tool at start).
        self.from = if self.index == 0 {
            *tool
        } else {
            self.waypoints[self.index - 1].pose
        };
        let name = self.waypoints[self.index].spec.subtask.clone();
        if self.current_subtask.as_deref() != Some(name.as_str()) {
            if let Some(prev) = self.current_subtask.take() {
                markers.push(MarkerEvent {
                    subtask: prev,
                    begin: false,
                });
            }
            markers.push(MarkerEvent {
                subtask: name.clone(),
                begin: true,
            });
            self.current_subtask = Some(name);
        }
        self.phase = Phase::Moving { t0: t };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Waypoint;

    fn wp(frame: &str, z: f64) -> Waypoint {
        serde_saphyr::from_str(&format!(
            "{{subtask: s, frame: {frame}, position: [0.0, 0.0, {z}], duration: 1.0}}"
        ))
        .expect("waypoint")
    }

    #[test]
    fn a_grasp_frame_waypoint_resolves_to_the_part_frame_pose_it_spells_out() {
        // The bushing's grasp: 24 mm up its axis, tool down.
        let grasp = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.024),
            crate::math::rot_from_rpy([std::f64::consts::PI, 0.0, 0.0]),
        );
        assert_eq!(grasp_yaw_offset(&grasp), 0.0);
        let part = Isometry3::from_parts(
            Translation3::new(0.43, 0.17, 0.011),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7),
        );
        let place = Isometry3::from_parts(
            Translation3::new(0.45, -0.15, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, -0.3),
        );
        let r = resolve_waypoints(
            &[
                wp("part", 0.024),
                wp("grasp", 0.0),
                wp("place", 0.0255),
                wp("place_grasp", 0.0015),
            ],
            &part,
            &place,
            &grasp,
        );
        for (a, b) in [(&r[0], &r[1]), (&r[2], &r[3])] {
            let d = (a.pose.translation.vector - b.pose.translation.vector).norm();
            assert!(d < 1e-12, "{d}");
            assert!(a.pose.rotation.angle_to(&b.pose.rotation) < 1e-12);
        }
        // A grasp turned by 0.4 rad about the part's axis turns the tool with it; the same
        // grasp turned by π is the same grasp for two parallel fingers.
        for (turn, want) in [(0.4, 0.4), (0.4 + std::f64::consts::PI, 0.4)] {
            let g = Isometry3::from_parts(
                grasp.translation,
                UnitQuaternion::from_euler_angles(0.0, 0.0, turn) * grasp.rotation,
            );
            assert!((grasp_yaw_offset(&g) - want).abs() < 1e-9, "{turn}");
        }
    }
}
