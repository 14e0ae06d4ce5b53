//! What a trial needs of the cell, one trait per capability (openrr's arci pattern): the
//! simulation clock, the arm, the hand, the part tracker, contact sensing, the arm's kinematics
//! and the camera. [`World`] and [`CellCamera`] are the real implementations; the trial's unit
//! tests drive the same steps with kinematic doubles, without rapier or wgpu.

use super::scene::CellCamera;
use crate::assets::IkError;
use crate::camera::{CameraError, Frame};
use crate::world::{GripperCommand, PredictedContact, World, WorldError};
use nalgebra::Isometry3;

/// Simulated time.
pub trait Clock {
    /// Simulated time (s).
    fn time(&self) -> f64;
    /// The step (s).
    fn dt(&self) -> f64;
    /// Applies control and advances one step.
    fn step(&mut self) -> Result<(), WorldError>;
    /// Advances `seconds` (rounded to whole steps).
    fn run_for(&mut self, seconds: f64) -> Result<(), WorldError>;
}

/// The arm: joint state, position control, the tool's pose.
pub trait Arm {
    /// Arm joint positions (rad or m).
    fn arm_positions(&self) -> Vec<f64>;
    /// Arm joint velocities.
    fn arm_velocities(&self) -> Vec<f64>;
    /// Tracks these joint positions (with velocity feed-forward).
    fn set_position_targets(&mut self, q: &[f64], qd: Option<&[f64]>);
    /// Holds the current joint positions.
    fn hold_position(&mut self);
    /// `world_from_ee` now.
    fn ee_pose(&self) -> Isometry3<f64>;
    /// The names of the robot's links (contacts name them).
    fn link_names(&self) -> Vec<String>;
    /// Every link's world pose (for the animated recording).
    fn link_poses(&self) -> Vec<(String, Isometry3<f64>)>;
}

/// The gripper.
pub trait Hand {
    /// Opens or closes it.
    fn set_gripper(&mut self, command: GripperCommand);
    /// The last command.
    fn gripper_command(&self) -> GripperCommand;
    /// Finger joint positions.
    fn gripper_positions(&self) -> Vec<f64>;
    /// Finger joint velocities.
    fn gripper_velocities(&self) -> Vec<f64>;
}

/// Where the part is (the scorer's truth; perception never reads it).
pub trait PartTracker {
    /// `world_from_part` (None: no part in the cell).
    fn part_pose(&self) -> Option<Isometry3<f64>>;
}

/// Contact sensing.
pub trait Contacts {
    /// Touching pairs this step: (label, label, normal impulse N·s).
    fn contacts(&self) -> Vec<(String, String, f64)>;
}

/// The arm's model: forward and inverse kinematics, without moving anything.
pub trait Kinematics {
    /// `world_from_ee` at joint positions `q`.
    fn ee_pose_at(&self, q: &[f64]) -> Isometry3<f64>;
    /// Joint positions that put the tool at `world_from_ee`, searched from `seed`.
    fn solve_ik(&self, world_from_ee: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, IkError>;
    /// The first contact of a planned joint path with the cell (the part, at
    /// `world_from_part`, counts for the samples before `part_until`; at the samples in
    /// `actions` the gripper opens or closes).
    fn predict_contact(
        &self,
        path: &[Vec<f64>],
        part_until: usize,
        actions: &[usize],
        world_from_part: &Isometry3<f64>,
    ) -> Option<PredictedContact>;
}

/// Everything the execution of a plan touches.
pub trait Cell: Clock + Arm + Hand + PartTracker + Contacts + Kinematics {}
impl<T: Clock + Arm + Hand + PartTracker + Contacts + Kinematics> Cell for T {}

/// The cell's camera.
pub trait Camera {
    /// Renders the cell with the part at `world_from_part`.
    fn capture(&self, world_from_part: &Isometry3<f64>) -> Result<Frame, CameraError>;
    /// `world_from_camera`.
    fn world_from_camera(&self) -> Isometry3<f64>;
    /// The lens's distortion (default none: a pinhole camera).
    fn distortion(&self) -> crate::camera::Distortion {
        Default::default()
    }
    /// The camera's RGB image rectified to the pinhole K (default: as it is).
    fn rectify(&self, rgb: Vec<u8>) -> Vec<u8> {
        rgb
    }
}

impl Clock for World {
    fn time(&self) -> f64 {
        self.time
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn step(&mut self) -> Result<(), WorldError> {
        World::step(self)
    }
    fn run_for(&mut self, seconds: f64) -> Result<(), WorldError> {
        World::run_for(self, seconds)
    }
}

impl Arm for World {
    fn arm_positions(&self) -> Vec<f64> {
        World::arm_positions(self)
    }
    fn arm_velocities(&self) -> Vec<f64> {
        World::arm_velocities(self)
    }
    fn set_position_targets(&mut self, q: &[f64], qd: Option<&[f64]>) {
        World::set_position_targets(self, q, qd)
    }
    fn hold_position(&mut self) {
        World::hold_position(self)
    }
    fn ee_pose(&self) -> Isometry3<f64> {
        World::ee_pose(self)
    }
    fn link_names(&self) -> Vec<String> {
        self.robot.model.links.clone()
    }
    fn link_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        World::link_poses(self)
    }
}

impl Hand for World {
    fn set_gripper(&mut self, command: GripperCommand) {
        World::set_gripper(self, command)
    }
    fn gripper_command(&self) -> GripperCommand {
        self.robot.gripper_command()
    }
    fn gripper_positions(&self) -> Vec<f64> {
        World::gripper_positions(self)
    }
    fn gripper_velocities(&self) -> Vec<f64> {
        World::gripper_velocities(self)
    }
}

impl PartTracker for World {
    fn part_pose(&self) -> Option<Isometry3<f64>> {
        World::part_pose(self)
    }
}

impl Contacts for World {
    fn contacts(&self) -> Vec<(String, String, f64)> {
        World::contacts(self)
    }
}

impl Kinematics for World {
    fn ee_pose_at(&self, q: &[f64]) -> Isometry3<f64> {
        self.robot.model_ee_pose(q)
    }
    fn solve_ik(&self, world_from_ee: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, IkError> {
        self.robot.solve_ik(world_from_ee, seed)
    }
    fn predict_contact(
        &self,
        path: &[Vec<f64>],
        part_until: usize,
        actions: &[usize],
        world_from_part: &Isometry3<f64>,
    ) -> Option<PredictedContact> {
        self.sweep_path(path, part_until, actions, world_from_part)
    }
}

impl Camera for CellCamera {
    fn capture(&self, world_from_part: &Isometry3<f64>) -> Result<Frame, CameraError> {
        CellCamera::capture(self, world_from_part)
    }
    fn world_from_camera(&self) -> Isometry3<f64> {
        self.world_from_camera
    }
    fn distortion(&self) -> crate::camera::Distortion {
        CellCamera::distortion(self)
    }
    fn rectify(&self, rgb: Vec<u8>) -> Vec<u8> {
        CellCamera::rectify(self, rgb)
    }
}
