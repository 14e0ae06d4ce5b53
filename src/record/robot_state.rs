//! What the demonstration and the trials record of the robot at every sample: its joint
//! states, the tool's pose, the gripper, and every link's frame on `/tf`.

use super::mcap_file::{McapRecorder, RecordError};
use super::messages::{
    FrameTransform, FrameTransforms, GripperMsg, JointStateMsg, PoseInFrame, PoseMsg, Time, topics,
};
use nalgebra::Isometry3;

impl McapRecorder {
    /// The joint states, the tool's pose `world_from_ee` and the gripper (`open` / `close`, the
    /// finger positions: the joints after the `n_arm` arm joints) at simulation time `t`.
    pub fn write_robot_state(
        &mut self,
        t: f64,
        joints: JointStateMsg,
        n_arm: usize,
        gripper: &str,
        world_from_ee: &Isometry3<f64>,
    ) -> Result<(), RecordError> {
        let stamp = Time::from_secs(t);
        let fingers = joints.position[n_arm.min(joints.position.len())..].to_vec();
        self.write(topics::JOINT_STATES, t, &joints)?;
        let ee = PoseInFrame {
            timestamp: stamp,
            frame_id: "world".into(),
            pose: PoseMsg::from_iso(world_from_ee),
        };
        self.write(topics::EE_POSE, t, &ee)?;
        let gripper = GripperMsg {
            timestamp: stamp,
            command: gripper.into(),
            finger_positions: fingers,
        };
        self.write(topics::GRIPPER, t, &gripper)
    }

    /// Every frame's world pose on `/tf` at simulation time `t`, as children of `world`.
    pub fn write_frames<'a>(
        &mut self,
        t: f64,
        frames: impl IntoIterator<Item = (&'a str, &'a Isometry3<f64>)>,
    ) -> Result<(), RecordError> {
        let stamp = Time::from_secs(t);
        let transforms = frames
            .into_iter()
            .map(|(name, pose)| {
                let p = PoseMsg::from_iso(pose);
                FrameTransform {
                    timestamp: stamp,
                    parent_frame_id: "world".into(),
                    child_frame_id: name.into(),
                    translation: p.position,
                    rotation: p.orientation,
                }
            })
            .collect();
        self.write(topics::TF, t, &FrameTransforms { transforms })
    }
}
