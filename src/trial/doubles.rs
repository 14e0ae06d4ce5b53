//! Test doubles of the cell and the camera: a kinematic gantry whose three joints are the
//! tool's x, y, z (it tracks its position targets exactly, or not at all when stuck), a part
//! that is held while the closed fingers are at it and drops to the floor when they open, and
//! a camera that shows a fixed number of part pixels.

use super::cell::{Arm, Camera, Clock, Contacts, Hand, Kinematics, PartTracker};
use super::scene::PART_ID;
use crate::assets::IkError;
use crate::camera::{CameraError, Frame};
use crate::world::{GripperCommand, PredictedContact, WorldError};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A three-axis gantry with a parallel gripper over a floor.
pub(super) struct Gantry {
    pub time: f64,
    pub dt: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    target: (Vec<f64>, Vec<f64>),
    /// The arm ignores its targets.
    pub stuck: bool,
    /// The fingers close on nothing (the part slips out).
    pub slips: bool,
    pub gripper: GripperCommand,
    pub part: Isometry3<f64>,
    /// The part in the tool frame while it is held.
    held: Option<Vector3<f64>>,
    /// The part's rest height on the floor.
    pub floor_z: f64,
    /// The part pose the last motion check was asked about.
    pub checked_part: std::cell::Cell<Option<Isometry3<f64>>>,
    /// Reported every step.
    pub contacts: Vec<(String, String, f64)>,
}

impl Gantry {
    pub fn new(q: [f64; 3], part: Isometry3<f64>) -> Self {
        Self {
            time: 0.0,
            dt: 0.01,
            q: q.to_vec(),
            qd: vec![0.0; 3],
            target: (q.to_vec(), vec![0.0; 3]),
            stuck: false,
            slips: false,
            gripper: GripperCommand::Open,
            part,
            held: None,
            floor_z: part.translation.vector.z,
            checked_part: std::cell::Cell::new(None),
            contacts: Vec::new(),
        }
    }
    fn tool(&self) -> Vector3<f64> {
        Vector3::new(self.q[0], self.q[1], self.q[2])
    }
}

impl Clock for Gantry {
    fn time(&self) -> f64 {
        self.time
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn step(&mut self) -> Result<(), WorldError> {
        if !self.stuck {
            (self.q, self.qd) = self.target.clone();
        }
        let tool = self.tool();
        match (self.gripper, self.held) {
            (GripperCommand::Close, None) if !self.slips => {
                let d = self.part.translation.vector - tool;
                if d.xy().norm() < 0.005 && d.z.abs() < 0.03 {
                    self.held = Some(d);
                }
            }
            (GripperCommand::Open, Some(_)) => {
                self.held = None;
                self.part.translation.vector.z = self.floor_z;
            }
            _ => {}
        }
        if let Some(d) = self.held {
            self.part.translation.vector = tool + d;
        }
        self.time += self.dt;
        Ok(())
    }
    fn run_for(&mut self, seconds: f64) -> Result<(), WorldError> {
        for _ in 0..(seconds / self.dt).round() as usize {
            self.step()?;
        }
        Ok(())
    }
}

impl Arm for Gantry {
    fn arm_positions(&self) -> Vec<f64> {
        self.q.clone()
    }
    fn arm_velocities(&self) -> Vec<f64> {
        self.qd.clone()
    }
    fn set_position_targets(&mut self, q: &[f64], qd: Option<&[f64]>) {
        self.target = (q.to_vec(), qd.map_or_else(|| vec![0.0; 3], <[f64]>::to_vec));
    }
    fn hold_position(&mut self) {
        self.target = (self.q.clone(), vec![0.0; 3]);
    }
    fn ee_pose(&self) -> Isometry3<f64> {
        self.ee_pose_at(&self.q)
    }
    fn link_names(&self) -> Vec<String> {
        vec!["finger".into()]
    }
    fn link_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        vec![("finger".into(), self.ee_pose())]
    }
}

impl Hand for Gantry {
    fn set_gripper(&mut self, command: GripperCommand) {
        self.gripper = command;
    }
    fn gripper_command(&self) -> GripperCommand {
        self.gripper
    }
    fn gripper_positions(&self) -> Vec<f64> {
        vec![0.0]
    }
    fn gripper_velocities(&self) -> Vec<f64> {
        vec![0.0]
    }
}

impl PartTracker for Gantry {
    fn part_pose(&self) -> Option<Isometry3<f64>> {
        Some(self.part)
    }
}

impl Contacts for Gantry {
    fn contacts(&self) -> Vec<(String, String, f64)> {
        self.contacts.clone()
    }
}

impl Kinematics for Gantry {
    fn ee_pose_at(&self, q: &[f64]) -> Isometry3<f64> {
        // The tool points down.
        Isometry3::from_parts(
            Translation3::new(q[0], q[1], q[2]),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
    }
    fn solve_ik(&self, world_from_ee: &Isometry3<f64>, _seed: &[f64]) -> Result<Vec<f64>, IkError> {
        Ok(world_from_ee.translation.vector.iter().copied().collect())
    }
    /// The gantry's tool is a point: it collides when a sample goes below the floor (z < 0).
    fn predict_contact(
        &self,
        path: &[Vec<f64>],
        _part_until: usize,
        _actions: &[usize],
        world_from_part: &Isometry3<f64>,
    ) -> Option<PredictedContact> {
        self.checked_part.set(Some(*world_from_part));
        path.iter()
            .position(|q| q[2] < 0.0)
            .map(|sample| PredictedContact {
                sample,
                link: "tool".into(),
                obstacle: "table".into(),
                clearance_m: 0.0,
            })
    }
}

/// A camera that renders a black image with `part_pixels` pixels of the part.
pub(super) struct StillCamera {
    pub world_from_camera: Isometry3<f64>,
    pub part_pixels: usize,
}

impl Camera for StillCamera {
    fn capture(&self, _world_from_part: &Isometry3<f64>) -> Result<Frame, CameraError> {
        let (width, height) = (640u32, 480u32);
        let n = (width * height) as usize;
        let ids = (0..n)
            .map(|i| if i < self.part_pixels { PART_ID } else { 0 })
            .collect();
        Ok(Frame {
            width,
            height,
            rgb: vec![0; n * 3],
            ids,
        })
    }
    fn world_from_camera(&self) -> Isometry3<f64> {
        self.world_from_camera
    }
}
