//! The cell: URDF loading and kinematics, compliant and position modes, gravity compensation,
//! the friction grasp.

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use simrig::world::{GripperCommand, World};

fn push(world: &mut World, force: Vector3<f64>, seconds: f64) -> anyhow::Result<()> {
    let n = (seconds / world.dt).round() as usize;
    for _ in 0..n {
        world.prepare_step();
        world.apply_ee_wrench(force, Vector3::zeros());
        world.step_prepared()?;
    }
    Ok(())
}

#[test]
fn bundled_urdf_fk_matches_independent_fk() -> anyhow::Result<()> {
    let scenario = common::default_scenario();
    let mut world = World::from_scenario(&scenario)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let limits = world.robot.arm_limits();
    let names = world.robot.arm_joint_names();
    for _ in 0..20 {
        let q: Vec<f64> = limits
            .iter()
            .map(|l| rng.random_range(l[0].max(-3.0)..l[1].min(3.0)))
            .collect();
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
        let poses = world.link_poses();
        assert_eq!(poses.len(), 10, "every non-empty link is a body");
        for (name, pose) in poses {
            let li = model.link_index(&name).expect("link");
            let expect = base * fk[li];
            let err = (pose.translation.vector - expect.translation.vector).norm();
            assert!(err < 1e-6, "{name}: position error {err} m at q = {q:?}");
            assert!(
                pose.rotation.angle_to(&expect.rotation) < 1e-5,
                "{name}: rotation error"
            );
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
    assert!(
        drift < 1e-3,
        "the part crept {:.1} mm in 5 s: {p0:?} -> {p1:?}",
        drift * 1e3
    );
    Ok(())
}

#[test]
fn compliant_arm_with_exact_compensation_stays_put() -> anyhow::Result<()> {
    let mut world = World::from_scenario(&common::default_scenario())?;
    world.set_compliant();
    let p0 = world.ee_pose().translation.vector;
    world.run_for(5.0)?;
    let drift = (world.ee_pose().translation.vector - p0).norm();
    assert!(
        drift < 1e-3,
        "end effector drifted {:.2} mm in 5 s",
        drift * 1e3
    );
    Ok(())
}

#[test]
fn model_based_compensation_holds_and_a_model_error_sags() -> anyhow::Result<()> {
    let exact =
        common::default_text_with("gravity_compensation: exact", "gravity_compensation: model");
    let dir = common::root().join("scenarios");
    let s = common::scenario_from_text(&dir, ".test_model_comp.yaml", &exact)?;
    let mut world = World::from_scenario(&s)?;
    world.set_compliant();
    let p0 = world.ee_pose().translation.vector;
    world.run_for(3.0)?;
    let drift = (world.ee_pose().translation.vector - p0).norm();
    assert!(
        drift < 1e-3,
        "model-based compensation drifted {:.2} mm in 3 s",
        drift * 1e3
    );

    let wrong = exact.replace(
        "gravity_compensation: model",
        "gravity_compensation: model, model_mass_scale: 0.9",
    );
    let s = common::scenario_from_text(&dir, ".test_model_comp.yaml", &wrong)?;
    let mut world = World::from_scenario(&s)?;
    world.set_compliant();
    let p0 = world.ee_pose().translation.vector;
    world.run_for(1.0)?;
    let dz = world.ee_pose().translation.vector.z - p0.z;
    let _ = std::fs::remove_file(dir.join(".test_model_comp.yaml"));
    assert!(
        dz < -0.01,
        "a 10 % mass error should make the arm sink, dz = {:.1} mm",
        dz * 1e3
    );
    Ok(())
}

#[test]
fn a_push_moves_the_compliant_arm_and_position_mode_resists_it() -> anyhow::Result<()> {
    let force = Vector3::new(10.0, 0.0, 0.0);
    let mut world = World::from_scenario(&common::default_scenario())?;
    world.set_compliant();
    let p0 = world.ee_pose().translation.vector;
    push(&mut world, force, 0.5)?;
    let d = world.ee_pose().translation.vector - p0;
    assert!(
        d.x > 0.01,
        "a 10 N push moved the compliant tool only {:.1} mm along x",
        d.x * 1e3
    );
    assert!(
        d.x > 0.8 * d.norm(),
        "the tool moved off the push direction: {d:?}"
    );

    let mut world = World::from_scenario(&common::default_scenario())?;
    world.hold_position();
    let p0 = world.ee_pose().translation.vector;
    push(&mut world, force, 0.5)?;
    let held = (world.ee_pose().translation.vector - p0).norm();
    // Joint stiffness 3000 N·m/rad with ~0.5 m lever arms: about a millimetre.
    assert!(
        held < 3e-3 && held < d.x / 10.0,
        "position mode deflected {:.2} mm",
        held * 1e3
    );
    Ok(())
}

#[test]
fn gripper_lifts_the_brass_part_from_the_table_by_friction() -> anyhow::Result<()> {
    let mut world = World::from_scenario(&common::default_scenario())?;
    let part_pose = Isometry3::from_parts(
        Translation3::new(0.40, -0.05, 0.0),
        UnitQuaternion::identity(),
    );
    world.set_part_pose(&part_pose);
    let down = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::PI, 0.0);
    let grasp = |z: f64| Isometry3::from_parts(Translation3::new(0.40, -0.05, z), down);
    let mut q = world
        .robot
        .solve_ik(&grasp(0.022), &world.arm_positions())?;
    world.set_joint_positions(&q, Some(0.02));
    world.set_position_targets(&q, None);
    world.run_for(0.3)?;
    world.set_gripper(GripperCommand::Close);
    world.run_for(0.6)?;
    let rel0 = world.ee_pose().inverse() * world.part_pose().expect("part");
    let z0 = world.part_pose().expect("part").translation.vector.z;
    // Lift 10 cm in 1.5 s along a straight line, re-solving IK every 10 ms.
    for k in 1..=150 {
        let z = 0.022 + 0.1 * (k as f64 / 150.0);
        q = world.robot.solve_ik(&grasp(z), &q)?;
        world.set_position_targets(&q, None);
        world.run_for(0.01)?;
    }
    world.run_for(0.5)?;
    let rel1 = world.ee_pose().inverse() * world.part_pose().expect("part");
    let lift = world.part_pose().expect("part").translation.vector.z - z0;
    let slip = (rel1.translation.vector - rel0.translation.vector).norm();
    assert!(lift > 0.095, "the part rose only {:.1} mm", lift * 1e3);
    assert!(
        slip < 2e-3,
        "the part slipped {:.2} mm in the fingers",
        slip * 1e3
    );
    let fingers = world.gripper_positions();
    assert!(
        fingers.iter().all(|f| (f - 0.008).abs() < 2e-3),
        "fingers should rest on the 16 mm shank: {fingers:?}"
    );
    Ok(())
}

#[test]
fn ik_reaches_random_reachable_poses() -> anyhow::Result<()> {
    let world = World::from_scenario(&common::default_scenario())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let joints = world.robot.arm_model_joints();
    let model = &world.robot.model;
    for _ in 0..20 {
        let q: Vec<f64> = world
            .robot
            .arm_limits()
            .iter()
            .map(|l| rng.random_range((l[0] * 0.5)..(l[1] * 0.5)))
            .collect();
        let target =
            world.robot.world_from_base * model.link_pose(world.robot.ee_link, &joints, &q);
        let sol = world.robot.solve_ik(&target, &world.arm_positions())?;
        let reached =
            world.robot.world_from_base * model.link_pose(world.robot.ee_link, &joints, &sol);
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-4);
    }
    let far = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.3), UnitQuaternion::identity());
    assert!(
        world.robot.solve_ik(&far, &world.arm_positions()).is_err(),
        "2 m is out of reach"
    );
    Ok(())
}

#[test]
fn physics_blow_ups_are_errors_not_panics() -> anyhow::Result<()> {
    // A joint torn far past its limit.
    let mut world = World::from_scenario(&common::default_scenario())?;
    let mut q = world.arm_positions();
    q[2] = 3.5; // elbow limit is ±2.8 rad
    world.set_joint_positions(&q, None);
    let err = world.step().expect_err("torn joint");
    assert!(err.to_string().contains("torn past its limits"), "{err}");
    // A non-finite state.
    let mut world = World::from_scenario(&common::default_scenario())?;
    world.run_for(0.01)?;
    let shoulder = world
        .robot
        .link_body(world.robot.model.link_index("shoulder_link").expect("link"))
        .expect("body");
    let mb = world
        .physics
        .multibody_joints
        .rigid_body_link(shoulder)
        .expect("multibody link")
        .multibody;
    world
        .physics
        .multibody_joints
        .get_multibody_mut(mb)
        .expect("multibody")
        .generalized_velocity_mut()[0] = f32::NAN;
    let err = world.step_prepared().expect_err("NaN detected");
    assert!(
        err.to_string().contains("blow-up") && err.to_string().contains("not finite"),
        "{err}"
    );
    Ok(())
}
