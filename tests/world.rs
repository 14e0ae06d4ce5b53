//! The cell: URDF loading, kinematics, compliant and position modes, friction grasp.

mod common;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use simrig::world::{GripperCommand, World};

#[test]
fn bundled_urdf_fk_matches_independent_fk() -> anyhow::Result<()> {
    let scenario = common::default_scenario();
    let mut world = World::from_scenario(&scenario)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let limits = world.robot.arm_limits();
    let names = world.robot.arm_joint_names();
    for _ in 0..20 {
        let q: Vec<f64> = limits.iter().map(|l| rng.random_range(l[0].max(-3.0)..l[1].min(3.0))).collect();
        world.set_joint_positions(&q, Some(0.01));
        let model = &world.robot.model;
        let mut q_by_joint = vec![0.0; model.joints.len()];
        for (n, v) in names.iter().zip(&q) {
            q_by_joint[model.joint_index(n).expect("arm joint")] = *v;
        }
        for g in world.robot.gripper_joint_names() {
            q_by_joint[model.joint_index(&g).expect("finger")] = 0.01;
        }
        let fk = model.forward_kinematics(&q_by_joint);
        let base = world.robot.world_from_base;
        for (name, pose) in world.link_poses() {
            let li = model.link_index(&name).expect("link");
            let expect = base * fk[li];
            let err = (pose.translation.vector - expect.translation.vector).norm();
            assert!(err < 1e-6, "{name}: position error {err} m at q = {q:?}");
            assert!(pose.rotation.angle_to(&expect.rotation) < 1e-5, "{name}: rotation error");
        }
        let ee = world.ee_pose();
        let ee_expect = base * fk[world.robot.ee_link];
        assert!((ee.translation.vector - ee_expect.translation.vector).norm() < 1e-6);
    }
    Ok(())
}

#[test]
fn part_rests_in_the_tray() -> anyhow::Result<()> {
    let scenario = common::default_scenario();
    let mut world = World::from_scenario(&scenario)?;
    world.run_for(0.3)?;
    let p0 = world.part_pose().expect("part").translation.vector;
    world.run_for(5.0)?;
    let p1 = world.part_pose().expect("part").translation.vector;
    let drift = (p1 - p0).norm();
    assert!(drift < 1e-3, "the part crept {:.1} mm in 5 s: {p0:?} -> {p1:?}", drift * 1e3);
    let _ = (Vector3::<f64>::zeros(), GripperCommand::Open);
    Ok(())
}
