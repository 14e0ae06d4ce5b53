//! A gripper from its own description package mounted on an arm from another (airo-models'
//! UR5e and Robotiq 2F-85, `scripts/setup-robots.sh`): the two URDFs compose into one robot whose
//! physics agrees with its forward kinematics, the linkage's <mimic> joints keep the pads
//! parallel and centred, and a mount that clashes or names no link is one line saying what to set.

mod common;

use simrig::scenario::Scenario;
use simrig::world::{GripperCommand, World};

fn ur5e() -> Scenario {
    Scenario::load(common::root().join("scenarios/ur5e_robotiq_bushing.yaml")).expect("ur5e")
}

/// Every link's pose in physics against the model's forward kinematics (mimics applied) at the
/// world's current joint positions: worst position error (m) and angle (rad).
fn physics_vs_fk(world: &World) -> (f64, f64) {
    let model = &world.robot.model;
    let mut q = vec![0.0; model.joints.len()];
    let arm = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ];
    for (name, v) in arm.iter().zip(world.arm_positions()) {
        q[model.joint_index(name).unwrap()] = v;
    }
    q[model.joint_index("robotiq_finger_joint").unwrap()] = world.gripper_positions()[0];
    model.apply_mimics(&mut q);
    let fk = model.forward_kinematics(&q);
    let mut worst = (0.0f64, 0.0f64);
    for (name, pose) in world.link_poses() {
        let expected = world.robot.world_from_base * fk[model.link_index(&name).unwrap()];
        worst.0 = worst
            .0
            .max((pose.translation.vector - expected.translation.vector).norm());
        worst.1 = worst.1.max(pose.rotation.angle_to(&expected.rotation));
    }
    worst
}

#[test]
fn a_mounted_gripper_moves_with_its_arm_in_physics_as_in_forward_kinematics() {
    let mut world = World::from_scenario(&ur5e()).expect("the UR5e with its Robotiq loads");
    let model = &world.robot.model;
    assert!(
        model
            .tool_path
            .as_ref()
            .unwrap()
            .ends_with("robotiq_2f_85.urdf")
    );
    for link in [
        "base_link_inertia",
        "robotiq_base_link",
        "robotiq_right_inner_finger_pad",
    ] {
        assert!(model.link_index(link).is_some(), "{link}");
    }
    let mount = model.joint_index("robotiq_mount").expect("the mount joint");
    assert_eq!(model.links[model.joints[mount].parent], "tool0");
    // The arm's empty `base_link` turns the arm by π: physics and FK agree on every link (the
    // loader underneath once dropped that turn), before and after closing the gripper.
    let (d, a) = physics_vs_fk(&world);
    assert!(d < 1e-5 && a < 1e-4, "at home: {d} m, {a} rad");
    world.hold_position();
    world.set_gripper(GripperCommand::Close);
    for _ in 0..1500 {
        world.step().expect("step");
    }
    let closed = world.gripper_positions()[0];
    assert!(closed > 0.79, "the knuckle closed to {closed} rad of 0.8");
    let (d, a) = physics_vs_fk(&world);
    assert!(d < 5e-4 && a < 5e-3, "closed: {d} m, {a} rad");
    // The linkage keeps the pads parallel and either side of the tool axis (they sweep along it
    // as they close: 2.3 mm past the tool point when shut).
    let poses: std::collections::HashMap<_, _> = world.link_poses().into_iter().collect();
    let (l, r) = (
        poses["robotiq_left_inner_finger_pad"],
        poses["robotiq_right_inner_finger_pad"],
    );
    let tool = world.ee_pose();
    let (lt, rt) = (
        (tool.inverse() * l).translation.vector,
        (tool.inverse() * r).translation.vector,
    );
    assert!(
        (lt + rt).xy().norm() < 1e-4,
        "pads off-centre: {lt:?} {rt:?}"
    );
    assert!(
        (lt.z - rt.z).abs() < 1e-4 && lt.z.abs() < 0.004,
        "{lt:?} {rt:?}"
    );
    let tilt = l.rotation.angle_to(
        &(r.rotation * nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI)),
    );
    assert!(tilt < 5e-3, "pads not parallel: {tilt} rad");
}

#[test]
fn a_mount_that_clashes_names_no_link_or_no_file_is_one_line_saying_what_to_set() {
    let text = std::fs::read_to_string(common::root().join("scenarios/ur5e_robotiq_bushing.yaml"))
        .unwrap()
        .replace("../sim/", &format!("{}/sim/", common::root().display()));
    let dir = tempfile::tempdir().unwrap();
    for (from, to, needles) in [
        (
            "    prefix: robotiq_",
            "    prefix: \"\"",
            &[
                "robot.tool.urdf",
                "robotiq_2f_85.urdf",
                "link \"base_link\"",
                "robot.tool.prefix",
            ][..],
        ),
        (
            "    parent_link: tool0",
            "    parent_link: tool9",
            &["robot.urdf", "ur5e.urdf", "link \"tool9\"", "\"flange\""][..],
        ),
        (
            "grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf",
            "grippers/robotiq_2f_86/urdf/robotiq_2f_86.urdf",
            &["robot.tool.urdf", "robotiq_2f_86.urdf", "cannot read URDF"][..],
        ),
    ] {
        let path = dir.path().join("bad_mount.yaml");
        assert!(text.contains(from));
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let line = common::teach_refused(&dir.path().join("rec"), &path);
        for needle in needles {
            assert!(line.contains(needle), "{needle:?} missing from: {line}");
        }
    }
}
