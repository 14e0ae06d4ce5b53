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
fn the_guiding_hand_holds_the_arm_above_the_tool_and_outside_the_part() -> anyhow::Result<()> {
    // demo.rrd draws the human's hand where a person holds the arm: behind the fingers, above
    // the tool point that sits inside a grasped part.
    let world = World::from_scenario(&common::default_scenario())?;
    let (hand, ee) = (world.hand_hold_point(), world.ee_pose());
    let up = -(ee.rotation * Vector3::z());
    let above = (hand - ee.translation.vector).dot(&up);
    let radius = 0.5 * world.part_model.as_ref().expect("part").mesh.diameter();
    assert!(above > radius, "the hand is {above} m above the tool point");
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
fn opening_fingers_let_the_part_down_where_it_was_held() -> anyhow::Result<()> {
    let mut world = World::from_scenario(&common::default_scenario())?;
    let (x, y) = (0.42, -0.08);
    world.set_part_pose(&Isometry3::from_parts(
        Translation3::new(x, y, 0.0),
        UnitQuaternion::identity(),
    ));
    let down = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::PI, 0.0);
    let tool = |z: f64| Isometry3::from_parts(Translation3::new(x, y, z), down);
    let mut q = world.robot.solve_ik(&tool(0.022), &world.arm_positions())?;
    world.set_joint_positions(&q, Some(0.02));
    world.set_position_targets(&q, None);
    world.run_for(0.3)?;
    world.set_gripper(GripperCommand::Close);
    world.run_for(0.6)?;
    // Hold it 3 mm above the table, then let go.
    q = world.robot.solve_ik(&tool(0.025), &q)?;
    world.set_position_targets(&q, None);
    world.run_for(0.5)?;
    let held = world.part_pose().expect("part").translation.vector;
    world.set_gripper(GripperCommand::Open);
    let speed = 0.05; // the default scenario's gripper speed (m/s)
    let mut fastest = 0.0_f64;
    for _ in 0..600 {
        world.run_for(0.001)?;
        fastest = world
            .gripper_velocities()
            .iter()
            .fold(fastest, |m, v| m.max(v.abs()));
    }
    let p = world.part_pose().expect("part");
    let moved = ((p.translation.vector.x - held.x).powi(2)
        + (p.translation.vector.y - held.y).powi(2))
    .sqrt();
    let tilt = (p.rotation * Vector3::z()).z.clamp(-1.0, 1.0).acos();
    assert!(
        fastest <= 1.5 * speed,
        "fingers opened at {fastest:.3} m/s, the gripper's speed is {speed}"
    );
    assert!(
        moved < 2e-3 && tilt < 0.05,
        "the released part moved {:.1} mm and tilted {:.1}°",
        moved * 1e3,
        tilt.to_degrees()
    );
    assert!(
        world.gripper_positions().iter().all(|f| *f > 0.018),
        "fingers open"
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

/// The reference part's `part.yaml` in `dir` with `edit` applied and its mesh given by `mesh`
/// (file name, bytes).
fn part_variant(
    dir: &std::path::Path,
    edit: &[(&str, &str)],
    mesh: (&str, &[u8]),
) -> anyhow::Result<simrig::assets::PartModel> {
    let mut text =
        std::fs::read_to_string(common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    for (from, to) in edit {
        assert!(text.contains(from), "part.yaml has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    std::fs::write(dir.join(mesh.0), mesh.1)?;
    let p = dir.join(format!("{}.yaml", mesh.0));
    std::fs::write(&p, text)?;
    Ok(simrig::assets::PartModel::load(&p)?)
}

#[test]
fn a_cad_export_with_its_origin_elsewhere_gets_its_part_frame_from_origin() -> anyhow::Result<()> {
    // The bushing as a CAD tool might export it: lying along y, 10 cm off its origin. `origin`
    // names where the part frame is in the mesh, and the part comes back as the original.
    let dir = tempfile::tempdir()?;
    let m =
        simrig::assets::PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    let mesh_from_part = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.1, -0.2, 0.05),
        nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
    );
    let mut moved = m.mesh.clone();
    moved
        .vertices
        .iter_mut()
        .for_each(|v| *v = mesh_from_part * *v);
    let ply = simrig::dataset::pvnet::model_ply(&moved);
    let posed = part_variant(
        dir.path(),
        &[(
            "mesh: bushing.stl",
            "mesh: moved.ply\norigin: {position: [0.1, -0.2, 0.05], rpy: [1.5707963267948966, 0.0, 0.0]}",
        )],
        ("moved.ply", ply.as_bytes()),
    )?;
    // Only translated: `bottom_center` finds the frame (the bushing's is its bottom centre).
    let mut shifted = m.mesh.clone();
    shifted
        .vertices
        .iter_mut()
        .for_each(|v| v.coords += nalgebra::Vector3::new(0.1, -0.2, 0.05));
    let ply = simrig::dataset::pvnet::model_ply(&shifted);
    let found = part_variant(
        dir.path(),
        &[(
            "mesh: bushing.stl",
            "mesh: shifted.ply\norigin: bottom_center",
        )],
        ("shifted.ply", ply.as_bytes()),
    )?;
    for (name, other) in [("pose", &posed), ("bottom_center", &found)] {
        // Every vertex on one of the original's (the PLY round trip may reorder them).
        let nearest = |a: &nalgebra::Point3<f64>| {
            (m.mesh.vertices.iter())
                .map(|b| (a - b).norm())
                .fold(f64::INFINITY, f64::min)
        };
        let worst = other.mesh.vertices.iter().map(nearest).fold(0.0, f64::max);
        assert!(
            worst < 1e-6,
            "{name}: a vertex {worst} m from the original's"
        );
        assert!((other.mass - m.mass).abs() < 1e-6 * m.mass, "{name}: mass");
        let com = |p: &simrig::assets::PartModel| p.mesh.mass_properties(p.density).unwrap().com;
        assert!(
            (com(other) - com(&m)).norm() < 1e-6,
            "{name}: centre of mass"
        );
    }
    Ok(())
}

#[test]
fn a_mesh_in_millimetres_or_as_ply_gives_the_same_part_as_in_metres() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let m =
        simrig::assets::PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    let mm_stl = std::fs::read(common::root().join("tests/bad/parts/bushing_mm.stl"))?;
    let mm = part_variant(
        dir.path(),
        &[("mesh: bushing.stl", "mesh: b_mm.stl\nunits: mm")],
        ("b_mm.stl", &mm_stl),
    )?;
    let ply = simrig::dataset::pvnet::model_ply(&m.mesh);
    let as_ply = part_variant(
        dir.path(),
        &[("mesh: bushing.stl", "mesh: b.ply")],
        ("b.ply", ply.as_bytes()),
    )?;
    for other in [&mm, &as_ply] {
        assert!(
            (other.mass - m.mass).abs() < 1e-6 * m.mass,
            "{} vs {}",
            other.mass,
            m.mass
        );
        assert_eq!(other.mesh.triangles.len(), m.mesh.triangles.len());
        assert!((other.mesh.diameter() - m.mesh.diameter()).abs() < 1e-6);
    }
    let worst = mm
        .mesh
        .vertices
        .iter()
        .zip(&m.mesh.vertices)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "vertices differ by {worst} m");
    // Without `units: mm` the same file is 1000 times too large, and the error says what to set.
    let e = part_variant(
        dir.path(),
        &[("mesh: bushing.stl", "mesh: b_mm2.stl")],
        ("b_mm2.stl", &mm_stl),
    )
    .map(|_| ())
    .expect_err("a mesh in mm read as metres")
    .to_string();
    assert!(
        e.contains("m across") && e.contains("set `units: mm`"),
        "{e}"
    );
    // An unknown material preset lists the known ones.
    let e = part_variant(
        dir.path(),
        &[("material: brass", "material: unobtainium")],
        (
            "b3.stl",
            &std::fs::read(common::root().join("sim/parts/brass_bushing/bushing.stl"))?,
        ),
    )
    .map(|_| ())
    .expect_err("unknown preset")
    .to_string();
    assert!(
        e.contains("unobtainium") && e.contains("stainless_steel"),
        "{e}"
    );
    Ok(())
}

/// Appends a closed box with corners `lo` and `hi` to `mesh`.
fn add_box(lo: [f64; 3], hi: [f64; 3], mesh: &mut simrig::assets::TriMeshData) {
    let half = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
    let centre = nalgebra::Vector3::from([0, 1, 2].map(|k| 0.5 * (hi[k] + lo[k])));
    let b = simrig::assets::TriMeshData::cuboid(half);
    let base = mesh.vertices.len() as u32;
    mesh.vertices.extend(b.vertices.iter().map(|v| v + centre));
    mesh.triangles
        .extend(b.triangles.iter().map(|t| t.map(|i| base + i)));
}

#[test]
fn the_convex_decomposition_of_a_part_with_a_hole_leaves_the_hole_open() {
    use simrig::world::convex_decomposition;
    // A 40 mm square frame, 8 mm thick, around a 20 mm square hole.
    let mut frame = simrig::assets::TriMeshData {
        vertices: vec![],
        triangles: vec![],
    };
    let (o, i, t) = (0.02, 0.01, 0.008);
    add_box([-o, -o, 0.0], [-i, o, t], &mut frame);
    add_box([i, -o, 0.0], [o, o, t], &mut frame);
    add_box([-i, -o, 0.0], [i, -i, t], &mut frame);
    add_box([-i, i, 0.0], [i, o, t], &mut frame);
    let shape = convex_decomposition(&frame);
    let down = |x: f32, y: f32| {
        let ray = rapier3d::parry::query::Ray::new(
            rapier3d::math::Vector::new(x, y, 0.05),
            rapier3d::math::Vector::new(0.0, 0.0, -1.0),
        );
        shape.cast_local_ray(&ray, 1.0, true)
    };
    assert!(
        down(0.0, 0.0).is_none(),
        "a ray through the hole hits the part"
    );
    assert!(
        down(0.003, -0.004).is_none(),
        "a ray through the hole hits the part"
    );
    assert!(
        down(-0.015, 0.0).is_some(),
        "a ray onto the frame misses it"
    );
    assert!(down(0.0, 0.015).is_some(), "a ray onto the frame misses it");
    // The convex hull, for comparison, fills the hole.
    let pts: Vec<_> = frame
        .vertices
        .iter()
        .map(|p| rapier3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let hull = rapier3d::geometry::SharedShape::convex_hull(&pts).expect("hull");
    let ray = rapier3d::parry::query::Ray::new(
        rapier3d::math::Vector::new(0.0, 0.0, 0.05),
        rapier3d::math::Vector::new(0.0, 0.0, -1.0),
    );
    assert!(hull.cast_local_ray(&ray, 1.0, true).is_some());
}

#[test]
fn without_a_declared_symmetry_the_bushing_is_found_turned_about_its_axis() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let stl = std::fs::read(common::root().join("sim/parts/brass_bushing/bushing.stl"))?;
    let p = part_variant(
        dir.path(),
        &[
            ("mesh: bushing.stl", "mesh: b.stl"),
            (
                "symmetry:\n  kind: continuous       # rotation about the axis is not observable\n  axis: [0.0, 0.0, 1.0]\n",
                "",
            ),
        ],
        ("b.stl", &stl),
    )?;
    match p.symmetry {
        simrig::assets::Symmetry::Continuous { axis } => {
            assert!((axis.into_inner() - Vector3::z()).norm() < 1e-9, "{axis:?}")
        }
        other => panic!("detected {other:?}"),
    }
    Ok(())
}

#[test]
fn a_nearly_closed_mesh_loads_and_an_open_shell_does_not() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    // The bushing with one triangle doubled (as CAD exports and public meshes sometimes have):
    // three of its edges are now shared by three triangles.
    let stl = std::fs::read(common::root().join("sim/parts/brass_bushing/bushing.stl"))?;
    let n = u32::from_le_bytes([stl[80], stl[81], stl[82], stl[83]]);
    let mut doubled = stl.clone();
    doubled[80..84].copy_from_slice(&(n + 1).to_le_bytes());
    doubled.extend_from_slice(&stl[84..134]);
    let p = part_variant(
        dir.path(),
        &[("mesh: bushing.stl", "mesh: doubled.stl")],
        ("doubled.stl", &doubled),
    )?;
    let reference =
        simrig::assets::PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml"))?;
    let defective = p.mesh.defective_edge_fraction();
    assert!(
        defective > 0.0 && defective < simrig::assets::MAX_DEFECTIVE_EDGES,
        "{defective}"
    );
    // The doubled triangle adds its tetrahedron once more: the mass moves by a sliver.
    assert!((p.mass - reference.mass).abs() < 0.02 * reference.mass);
    // Half of the bushing's triangles: an open shell, refused.
    let mut half = stl[..84].to_vec();
    half[80..84].copy_from_slice(&(n / 2).to_le_bytes());
    half.extend_from_slice(&stl[84..84 + 50 * (n as usize / 2)]);
    let e = part_variant(
        dir.path(),
        &[("mesh: bushing.stl", "mesh: half.stl")],
        ("half.stl", &half),
    )
    .map(|_| ())
    .expect_err("an open shell")
    .to_string();
    assert!(
        e.contains("not a closed") && e.contains("% of its edges"),
        "{e}"
    );
    Ok(())
}
