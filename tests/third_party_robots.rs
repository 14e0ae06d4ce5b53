//! Robot descriptions simrig did not write, installed as packages (example-robot-data from PyPI,
//! `scripts/setup-robots.sh`; `scripts/run-tests.sh` puts it on AMENT_PREFIX_PATH): they resolve
//! through the package search path, their `<mimic>` fingers move together in physics and in
//! forward kinematics, and a redundant arm's IK stays by the configuration it was seeded with.

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use simrig::scenario::Scenario;
use simrig::world::World;

fn panda() -> Scenario {
    Scenario::load(common::root().join("scenarios/panda_bushing.yaml")).expect("panda scenario")
}

#[test]
fn a_package_robot_resolves_through_the_search_path_and_a_missing_one_says_how_to_get_it() {
    let world = World::from_scenario(&panda()).expect("the Panda loads from its package");
    let path = world.robot.model.path.to_string_lossy().into_owned();
    assert!(
        path.ends_with("share/example-robot-data/robots/panda_description/urdf/panda.urdf"),
        "{path}"
    );
    assert_eq!(world.robot.arm_dofs(), 7);
    // Without the search path the scenario is one line naming the package and the fix.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_simrig"))
        .args(["teach", "scenarios/panda_bushing.yaml", "--recordings"])
        .arg(tempfile::tempdir().unwrap().path())
        .current_dir(common::root())
        .env_remove("AMENT_PREFIX_PATH")
        .env_remove("ROS_PACKAGE_PATH")
        .env_remove("SIMRIG_PACKAGE_PATH")
        .output()
        .expect("run simrig");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let line = stderr.trim();
    assert_eq!(line.lines().count(), 1, "{line}");
    for needle in [
        "panda_bushing.yaml",
        "robot.urdf",
        "\"example-robot-data\" not found",
        "AMENT_PREFIX_PATH (unset)",
        "make robots",
    ] {
        assert!(line.contains(needle), "{needle:?} missing from: {line}");
    }
}

#[test]
fn mimic_fingers_move_together_in_physics_and_in_forward_kinematics() {
    let mut world = World::from_scenario(&panda()).expect("panda");
    let model = world.robot.model.clone();
    let (j1, j2) = (
        model.joint_index("panda_finger_joint1").unwrap(),
        model.joint_index("panda_finger_joint2").unwrap(),
    );
    assert_eq!(model.joints[j2].mimic.map(|m| m.leader), Some(j1));
    // FK: setting the leader alone opens both fingers symmetrically about the hand.
    let mut q = vec![0.0; model.joints.len()];
    q[j1] = 0.03;
    let fk = model.forward_kinematics(&q);
    let (hand, left, right) = (
        model.link_index("panda_hand").unwrap(),
        model.link_index("panda_leftfinger").unwrap(),
        model.link_index("panda_rightfinger").unwrap(),
    );
    let l = (fk[hand].inverse() * fk[left]).translation.vector;
    let r = (fk[hand].inverse() * fk[right]).translation.vector;
    assert!(
        (l.y - 0.03).abs() < 1e-12 && (r.y + 0.03).abs() < 1e-12,
        "{l:?} {r:?}"
    );
    // Physics: the fingers start at the open position together, close on nothing at the same
    // rate and stop at the closed limit together, and open again together.
    let gap = |w: &World| {
        let g = w.gripper_positions();
        (g[0], g[1])
    };
    let (a, b) = gap(&world);
    assert!(
        (a - 0.02).abs() < 1e-4 && (b - 0.02).abs() < 1e-4,
        "{a} {b}"
    );
    world.hold_position();
    world.set_gripper(simrig::world::GripperCommand::Close);
    let mut worst: f64 = 0.0;
    for _ in 0..800 {
        world.step().expect("step");
        let (a, b) = gap(&world);
        worst = worst.max((a - b).abs());
    }
    let (a, b) = gap(&world);
    assert!(a < 1e-3 && b < 1e-3, "closed at {a} {b}");
    world.set_gripper(simrig::world::GripperCommand::Open);
    for _ in 0..800 {
        world.step().expect("step");
        let (a, b) = gap(&world);
        worst = worst.max((a - b).abs());
    }
    let (a, b) = gap(&world);
    assert!(
        (a - 0.02).abs() < 1.5e-3 && (b - 0.02).abs() < 1.5e-3,
        "open at {a} {b}"
    );
    assert!(
        worst < 2e-4,
        "the mimic finger lagged its leader by {worst} m"
    );
}

#[test]
fn a_redundant_arm_solves_ik_next_to_the_configuration_it_is_seeded_with() {
    let world = World::from_scenario(&panda()).expect("panda");
    let robot = &world.robot;
    let home = panda().file.robot.home.clone();
    // Seeds around home with the elbow turned (joint 3) one way or the other; the same target
    // 4 cm away: each solution stays by its own seed instead of jumping to one answer.
    let target = Isometry3::from_parts(
        Translation3::from(
            robot.model_ee_pose(&home).translation.vector + Vector3::new(0.04, -0.03, -0.08),
        ),
        robot.model_ee_pose(&home).rotation * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
    );
    for elbow in [-0.4, 0.0, 0.4] {
        let mut seed = home.clone();
        seed[2] += elbow;
        seed[0] -= elbow * 0.8; // keep the tool roughly where it was
        let q = robot.solve_ik(&target, &seed).expect("reachable");
        let reached = robot.model_ee_pose(&q);
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-4);
        let dist = q
            .iter()
            .zip(&seed)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        // The pose moves by a few centimetres: a nearby solution moves the joints by a few
        // tenths of a radian; a solution from another branch moves them by far more.
        assert!(
            dist < 0.6 && (q[2] - seed[2]).abs() < 0.2,
            "seed elbow {elbow}: solution {q:?} is {dist:.3} rad from its seed"
        );
    }
}

#[test]
fn a_tcp_offset_on_a_link_is_the_same_tool_as_a_link_at_that_offset() {
    // The Panda's hand link with the hand-to-TCP transform as `tcp_offset` is the same tool as
    // its `panda_hand_tcp` link: in forward kinematics, IK and physics.
    let text =
        std::fs::read_to_string(common::root().join("scenarios/panda_bushing.yaml")).unwrap();
    let text = text.replace(
        "  ee_link: panda_hand_tcp\n",
        "  ee_link: panda_hand\n  tcp_offset: {position: [0.0, 0.0, 0.1034]}\n",
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("offset.yaml");
    std::fs::write(
        &path,
        text.replace("../sim/", &format!("{}/sim/", common::root().display())),
    )
    .unwrap();
    let (by_link, by_offset) = (
        World::from_scenario(&panda()).expect("panda"),
        World::from_scenario(&Scenario::load(&path).expect("scenario")).expect("offset panda"),
    );
    let home = panda().file.robot.home.clone();
    let (a, b) = (
        by_link.robot.model_ee_pose(&home),
        by_offset.robot.model_ee_pose(&home),
    );
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
    assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    assert!(
        (by_link.ee_pose().translation.vector - by_offset.ee_pose().translation.vector).norm()
            < 1e-5
    );
    let target = Isometry3::from_parts(
        Translation3::from(a.translation.vector + Vector3::new(0.02, 0.0, -0.05)),
        a.rotation,
    );
    let q = by_offset.robot.solve_ik(&target, &home).expect("reachable");
    let reached = by_link.robot.model_ee_pose(&q);
    assert!((reached.translation.vector - target.translation.vector).norm() < 1e-4);
    // The guiding hand (demo.rrd) is drawn on the hand link, 10 cm above the tool point, either
    // way the tool is declared.
    let (h1, h2) = (by_link.hand_hold_point(), by_offset.hand_hold_point());
    assert!((h1 - h2).norm() < 1e-5);
    assert!(((h1 - by_link.ee_pose().translation.vector).norm() - 0.1034).abs() < 1e-4);
}

#[test]
fn bad_gripper_positions_and_mimics_are_one_line_naming_the_key_or_joint() {
    let dir = tempfile::tempdir().unwrap();
    // A gripper position outside the finger joint's limits (the bundled fingers: [0, 0.045] m).
    for (from, to, needle) in [
        (
            "    open_position: 0.02 ",
            "    open_position: 0.05 ",
            "robot.gripper.open_position: 0.05 is outside joint \"finger_left_joint\"'s limits [0, 0.045]",
        ),
        (
            "    open_position: 0.02 ",
            "    open_position: 0.02\n    closed_position: 0.02 ",
            "robot.gripper.closed_position: joint \"finger_left_joint\" closes at its open position 0.02",
        ),
    ] {
        let path = common::scenario(dir.path(), "bad_gripper", &[(from, to)]);
        let e = World::from_scenario(&Scenario::load(&path).unwrap())
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains(needle) && e.lines().count() == 1, "{e}");
    }
    // A <mimic> of a joint the URDF does not have, and a mimic of itself, in the Panda's URDF.
    let urdf = World::from_scenario(&panda())
        .unwrap()
        .robot
        .model
        .path
        .clone();
    let text = std::fs::read_to_string(&urdf).unwrap();
    for (to, needle) in [
        (
            "<mimic joint=\"panda_finger_joint9\"/>",
            "joint \"panda_finger_joint2\": mimic joint \"panda_finger_joint9\" does not exist",
        ),
        (
            "<mimic joint=\"panda_finger_joint2\"/>",
            "joint \"panda_finger_joint2\": mimic joint \"panda_finger_joint2\": expected a movable joint other than itself",
        ),
    ] {
        let bad = dir.path().join("bad_mimic.urdf");
        std::fs::write(
            &bad,
            text.replace("<mimic joint=\"panda_finger_joint1\"/>", to),
        )
        .unwrap();
        let e = simrig::assets::RobotModel::load(&bad)
            .expect_err("refused")
            .to_string();
        assert!(e.contains(needle) && e.contains("bad_mimic.urdf"), "{e}");
    }
}

#[test]
fn the_panda_hands_geometry_is_measured_from_its_own_finger_meshes() {
    // Measured from Franka's own collision meshes (example-robot-data), with the scenario's
    // open_position of 0.02 m per finger (mimicked): the pads 40 mm apart, closing to touch;
    // the finger tips about 1 cm below panda_hand_tcp (between the pads), the hand's underside
    // about 37 mm above it.
    let scenario = panda();
    let open = scenario
        .file
        .robot
        .gripper
        .as_ref()
        .unwrap()
        .open_position
        .get();
    let world = World::from_scenario(&scenario).expect("panda");
    let g = world.gripper_geometry().expect("a parallel-jaw hand");
    assert!(
        g.opening_m[0] < 0.001 && (g.opening_m[1] - 2.0 * open).abs() < 0.001,
        "{g:?}"
    );
    assert!((0.005..0.015).contains(&g.pad_z_m[1]), "{g:?}");
    assert!((-0.045..-0.030).contains(&g.palm_z_m), "{g:?}");
    assert!(g.pad_x_m[1] - g.pad_x_m[0] > 0.01, "{g:?}");
}

#[test]
fn every_scenario_in_the_repository_builds_its_cell() {
    // The robot scenarios name their descriptions by package:// URI: each resolves, loads and
    // builds its cell with the arm at home, the tool where the model's kinematics puts it.
    let mut names = Vec::new();
    for entry in std::fs::read_dir(common::root().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "yaml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let world =
                World::from_scenario(&s).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let home = s.file.robot.home.clone();
            let (physics, model) = (world.ee_pose(), world.robot.model_ee_pose(&home));
            assert!(
                (physics.translation.vector - model.translation.vector).norm() < 1e-4,
                "{}: the tool is at {:?} in physics, {:?} by the model",
                path.display(),
                physics.translation.vector,
                model.translation.vector
            );
            names.push(s.file.name.clone());
        }
    }
    names.sort();
    for robot in ["panda_bushing", "ur5e_robotiq_bushing", "z1_bushing"] {
        assert!(
            names.iter().any(|n| n == robot),
            "{robot} missing from {names:?}"
        );
    }
}

#[test]
fn convex_parts_replace_every_collision_mesh_and_cover_it() {
    // The Z1's gripper ships 43 000- and 23 000-triangle collision meshes; `collision_meshes:
    // convex_parts` hands the physics their convex decompositions instead.
    let path = common::root().join("scenarios/z1_bushing.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    let line = "  collision_meshes: convex_parts";
    assert!(text.lines().any(|l| l.starts_with(line)), "{text}");
    let dir = tempfile::tempdir().unwrap();
    let shipped = dir.path().join("z1_shipped.yaml");
    let text: Vec<&str> = text.lines().filter(|l| !l.starts_with(line)).collect();
    std::fs::write(
        &shipped,
        text.join("\n")
            .replace("../sim/", &format!("{}/sim/", common::root().display())),
    )
    .unwrap();
    let count = |s: &Scenario| {
        let w = World::from_scenario(s).expect("z1");
        let shapes: Vec<_> = w
            .physics
            .colliders
            .iter()
            .map(|(_, c)| c.shape().shape_type())
            .collect();
        let n = |t| shapes.iter().filter(|&&s| s == t).count();
        (
            n(rapier3d::geometry::ShapeType::TriMesh),
            n(rapier3d::geometry::ShapeType::Compound),
        )
    };
    let (tri, _) = count(&Scenario::load(&shipped).unwrap());
    assert!(
        tri >= 2,
        "as shipped, the gripper's meshes are triangle meshes ({tri})"
    );
    let (tri, compounds) = count(&Scenario::load(&path).unwrap());
    assert_eq!(tri, 0, "no triangle mesh left");
    assert!(compounds >= 2, "{compounds} convex decompositions");
    // The pieces cover the shipped mesh: 99 % of its vertices within 2 mm of one of them (VHACD
    // rounds off corners: the jaw face's outer corners, 3 cm off the part's plane, by up to 2 cm).
    let urdf = World::from_scenario(&Scenario::load(&path).unwrap())
        .unwrap()
        .robot
        .model
        .path;
    let stl = urdf
        .parent()
        .unwrap()
        .join("../meshes/collision/z1_GripperStator.STL");
    let mesh = simrig::assets::load_mesh(&stl).expect("the stator's mesh");
    let parts = simrig::world::convex_decomposition(&mesh);
    let distances: Vec<f32> = mesh
        .vertices
        .iter()
        .map(|v| {
            let p = simrig::math::v32(&v.coords);
            rapier3d::parry::query::PointQuery::distance_to_local_point(parts.as_ref(), p, true)
        })
        .collect();
    let far = distances.iter().filter(|&&d| d > 0.002).count();
    let worst = distances.iter().copied().fold(0.0f32, f32::max);
    assert!(
        far * 100 < distances.len() && worst < 0.02,
        "{far} of {} vertices more than 2 mm from the convex parts, the worst {worst} m",
        distances.len()
    );
}

#[test]
fn each_robots_own_bag_replays_to_a_pick_and_place() {
    // The Panda's mimic finger follows with slack, so a part held off-centre slides the pair
    // sideways: the gripper's events are read from both fingers' opening, not the driven one.
    for name in ["panda_bushing", "ur5e_robotiq_bushing", "z1_bushing"] {
        let dir = tempfile::tempdir().unwrap();
        let scenario = common::root().join(format!("scenarios/{name}.yaml"));
        let taught = dir.path().join("taught");
        let (code, _, err) = common::simrig_on(&taught, "teach", &scenario, &["--ros2"]);
        assert_eq!(code, 0, "{name}: {err}");
        let bag = taught.join(format!("{name}/demo_ros2"));
        let replayed = dir.path().join("replayed");
        let (code, _, err) = common::simrig_on(
            &replayed,
            "teach",
            &scenario,
            &["--replay", bag.to_str().unwrap()],
        );
        assert_eq!(code, 0, "{name}: {err}");
        assert!(
            err.contains("(picked)") && err.contains("(placed)"),
            "{name}: {err}"
        );
    }
}
