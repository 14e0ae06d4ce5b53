//! Grasps synthesised from the mesh for the scenario's gripper: measured from the robot's own
//! finger shapes, held in physics, near an engineer's choice, and a clear error when none fits.

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use simrig::assets::Symmetry;
use simrig::scenario::Scenario;
use simrig::world::{GripperCommand, World};

fn scenario(name: &str) -> Scenario {
    Scenario::load(common::root().join(format!("scenarios/{name}.yaml"))).expect(name)
}

/// A scenario from `name`'s text with `edit` applied, in `dir` with absolute asset paths, and
/// its part from `part_yaml`'s text (beside its mesh, which is copied).
fn variant(dir: &std::path::Path, name: &str, part: &str, part_edit: &[(&str, &str)]) -> Scenario {
    let root = common::root();
    let part_dir = root.join("sim/parts").join(part);
    let mut text = std::fs::read_to_string(part_dir.join("part.yaml")).unwrap();
    for (from, to) in part_edit {
        assert!(text.contains(from), "part.yaml has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    // The part's files (its mesh); not the folders beside them (the path-traced frames).
    for entry in std::fs::read_dir(&part_dir).unwrap().flatten() {
        if entry.path().is_file() {
            std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
        }
    }
    std::fs::write(dir.join("part.yaml"), text).unwrap();
    let s = std::fs::read_to_string(root.join(format!("scenarios/{name}.yaml"))).unwrap();
    let s = s
        .replace(&format!("../sim/parts/{part}/part.yaml"), "part.yaml")
        .replace("../sim/", &format!("{}/sim/", root.display()));
    let path = dir.join("scenario.yaml");
    std::fs::write(&path, s).unwrap();
    Scenario::load(&path).unwrap()
}

#[test]
fn the_bundled_grippers_geometry_is_measured_from_its_finger_shapes() {
    // The bundled hand (scripts/gen_assets.py): two 20 x 12 x 30 mm fingers, 0 to 40 mm apart,
    // the tool point at the middle of the pads, 15 mm below the palm.
    let world = World::from_scenario(&scenario("brass_bushing")).unwrap();
    let g = world.gripper_geometry().unwrap();
    let near = |a: f64, b: f64| (a - b).abs() < 1e-4;
    assert!(
        near(g.opening_m[0], 0.0) && near(g.opening_m[1], 0.04),
        "{g:?}"
    );
    assert!(
        near(g.pad_x_m[0], -0.01) && near(g.pad_x_m[1], 0.01),
        "{g:?}"
    );
    assert!(
        near(g.pad_z_m[0], -0.015) && near(g.pad_z_m[1], 0.015),
        "{g:?}"
    );
    assert!(near(g.palm_z_m, -0.015), "{g:?}");
}

#[test]
fn the_gripper_opens_only_as_wide_as_it_is_told_measured_on_its_own_finger_shapes() {
    let mut world = World::from_scenario(&scenario("brass_bushing")).unwrap();
    let set = world.limit_opening(0.013);
    assert!((0.013..0.0131).contains(&set), "opening set to {set} m");
    world.set_gripper(GripperCommand::Open);
    world.run_for(0.5).unwrap();
    for q in world.gripper_positions() {
        assert!((q - 0.0065).abs() < 2e-4, "a finger at {q} m, not 6.5 mm");
    }
    // The measured geometry (what grasps are synthesised for) is still the whole stroke, and
    // a width beyond it opens all the way.
    let g = world.gripper_geometry().unwrap();
    assert!((g.opening_m[1] - 0.04).abs() < 1e-6, "{g:?}");
    assert!((world.limit_opening(0.1) - 0.04).abs() < 1e-6);
}

#[test]
fn the_bushings_synthesised_grasp_is_beside_the_one_its_engineer_declared() {
    // The bushing without its grasp_frames: the best synthesised grasp is on its axis, across
    // the 16 mm shank, as high as the declared one within 3 mm (that one leaves the palm 5 mm
    // above the top; the synthesis asks for 3).
    let dir = tempfile::tempdir().unwrap();
    let declared = "grasp_frames:\n  # Tool centre point on the shank, 24 mm above the bottom (10 mm below its top: the palm\n  # clears it by 5 mm), tool z pointing down (from above).\n  - name: shank_from_above\n    position: [0.0, 0.0, 0.024]\n    rpy: [3.141592653589793, 0.0, 0.0]\n";
    let s = variant(
        dir.path(),
        "brass_bushing",
        "brass_bushing",
        &[(declared, "")],
    );
    let world = World::from_scenario(&s).unwrap();
    let part = world.part_model.as_ref().unwrap();
    let best = &part.grasps[0];
    let q = best.quality.as_ref().expect("synthesised");
    let p = best.part_from_tcp.translation.vector;
    assert!(p.x.hypot(p.y) < 1e-3, "{p:?}");
    assert!((p.z - 0.024).abs() < 3e-3, "{p:?}");
    assert!((q.width_m - 0.016).abs() < 2e-4, "{q:?}");
    // A turned part has one grasp per height: no two differ only by a turn about its axis.
    assert!(part.grasps.len() <= simrig::assets::grasps::MAX_GRASPS);
}

/// The grasp and its turns by the part's discrete symmetry (the ones a trial may choose).
fn equivalent_grasps(part: &simrig::assets::PartModel) -> Vec<(String, Isometry3<f64>)> {
    let (axis, order) = match part.symmetry {
        Symmetry::Discrete { axis, order } => (axis, order as usize),
        _ => (Vector3::z_axis(), 1),
    };
    let mut out = Vec::new();
    for g in &part.grasps {
        for k in 0..order {
            let turn = std::f64::consts::TAU * k as f64 / order as f64;
            let about = UnitQuaternion::from_axis_angle(&axis, turn);
            let name = format!("{} turned {:.0}°", g.name, turn.to_degrees());
            out.push((
                name,
                Isometry3::from_parts(Translation3::identity(), about) * g.part_from_tcp,
            ));
        }
    }
    out
}

/// Every grasp of the part, at every turn its symmetry allows, closes on it and lifts it 5 cm
/// without letting it slip. (Each turn meets different convex pieces of the part: before
/// `world::ScaledContacts`, the nut's grasp held at one turn and was squeezed out at another.)
fn every_grasp_lifts(s: &Scenario) {
    let world = World::from_scenario(s).unwrap();
    let grasps = equivalent_grasps(world.part_model.as_ref().unwrap());
    assert!(!grasps.is_empty());
    lifts(s, &grasps);
}

/// Each named tool pose in the part frame closes on the part and lifts it 5 cm without slip.
fn lifts(s: &Scenario, grasps: &[(String, Isometry3<f64>)]) {
    for (name, part_from_tcp) in grasps {
        let mut world = World::from_scenario(s).unwrap();
        let yaw = 0.3;
        let world_from_part = Isometry3::from_parts(
            Translation3::new(0.40, -0.05, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        world.set_part_pose(&world_from_part);
        world.run_for(0.2).unwrap();
        let rest = world.part_pose().unwrap();
        let tool = |dz: f64| Translation3::new(0.0, 0.0, dz) * rest * part_from_tcp;
        let mut q = world
            .robot
            .solve_ik(&tool(0.0), &world.arm_positions())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let open = s.file.robot.gripper.as_ref().unwrap().open_position.get();
        world.set_joint_positions(&q, Some(open));
        world.set_position_targets(&q, None);
        world.run_for(0.3).unwrap();
        world.set_gripper(GripperCommand::Close);
        world.run_for(0.6).unwrap();
        let held = world.ee_pose().inverse() * world.part_pose().unwrap();
        let z0 = world.part_pose().unwrap().translation.vector.z;
        for k in 1..=100 {
            q = world
                .robot
                .solve_ik(&tool(0.05 * k as f64 / 100.0), &q)
                .unwrap();
            world.set_position_targets(&q, None);
            world.run_for(0.01).unwrap();
        }
        world.run_for(0.3).unwrap();
        let lift = world.part_pose().unwrap().translation.vector.z - z0;
        let now = world.ee_pose().inverse() * world.part_pose().unwrap();
        let slip = (now.translation.vector - held.translation.vector).norm();
        assert!(
            lift > 0.045 && slip < 3e-3,
            "{} {}: lifted {:.1} mm, slipped {:.1} mm",
            s.file.name,
            name,
            lift * 1e3,
            slip * 1e3
        );
    }
}

#[test]
fn a_grasp_of_the_brackets_3_mm_upright_a_few_degrees_off_square_still_holds_it() {
    // Fingers meet the plate at one edge first; before `cell::CONTACT_RECYCLE_M` they kept that
    // first, still-separated contact and closed through the plate.
    let s = scenario("aluminium_l_bracket");
    let world = World::from_scenario(&s).unwrap();
    let best = world.part_model.as_ref().unwrap().grasps[0].clone();
    let off = Isometry3::rotation(Vector3::z() * 2f64.to_radians());
    lifts(
        &s,
        &[(format!("{} turned 2°", best.name), best.part_from_tcp * off)],
    );
}

#[test]
fn the_nut_squeezed_in_the_tray_stays_on_its_floor_square() {
    // Its eight convex pieces each stand on the floor; when rapier clustered their contacts
    // into four points the squeeze tilted the nut and sank it into the floor.
    let s = scenario("steel_hex_nut");
    let mut world = World::from_scenario(&s).unwrap();
    world.place_part([-0.0388, 0.0038], 0.85);
    world.run_for(0.3).unwrap();
    let rest = world.part_pose().unwrap();
    let floor = world.cell_floor_z();
    let g = world.part_model.as_ref().unwrap().grasps[0].clone();
    let tool = |dz: f64| Translation3::new(0.0, 0.0, dz) * rest * g.part_from_tcp;
    let open = s.file.robot.gripper.as_ref().unwrap().open_position.get();
    let mut q = world
        .robot
        .solve_ik(&tool(0.03), &world.arm_positions())
        .unwrap();
    world.set_joint_positions(&q, Some(open));
    for k in 1..=100 {
        q = world
            .robot
            .solve_ik(&tool(0.03 * (1.0 - k as f64 / 100.0)), &q)
            .unwrap();
        world.set_position_targets(&q, None);
        world.run_for(0.01).unwrap();
    }
    world.run_for(0.2).unwrap();
    world.set_gripper(GripperCommand::Close);
    let mut worst: (f64, f64) = (0.0, 0.0);
    for _ in 0..60 {
        world.run_for(0.01).unwrap();
        let p = world.part_pose().unwrap();
        let sink = floor - p.translation.vector.z;
        let tilt = (p.rotation * Vector3::z()).angle(&Vector3::z());
        worst = (worst.0.max(sink), worst.1.max(tilt));
    }
    assert!(
        worst.0 < 1e-4 && worst.1 < 1f64.to_radians(),
        "squeezed, the nut sank {:.2} mm into the floor and tilted {:.1}°",
        worst.0 * 1e3,
        worst.1.to_degrees()
    );
}

#[test]
fn every_synthesised_grasp_of_the_hex_nut_closes_on_it_and_lifts_it() {
    every_grasp_lifts(&scenario("steel_hex_nut"));
}

#[test]
fn every_synthesised_grasp_of_the_l_bracket_closes_on_it_and_lifts_it() {
    every_grasp_lifts(&scenario("aluminium_l_bracket"));
}

#[test]
fn a_part_no_grasp_fits_is_one_line_that_says_so_and_what_to_declare() {
    // The nut scaled 4x (72 mm across flats) does not fit the 40 mm gripper.
    let dir = tempfile::tempdir().unwrap();
    let s = variant(
        dir.path(),
        "steel_hex_nut",
        "steel_hex_nut",
        &[("units: mm\n", "units: mm\nscale: 4\n")],
    );
    let e = World::from_scenario(&s)
        .err()
        .expect("no grasp fits")
        .to_string();
    assert!(!e.contains('\n'), "{e}");
    assert!(
        e.contains("no grasp_frames declared")
            && e.contains("fits the gripper (opening 0.0 to 40.0 mm")
            && e.contains("declare grasp_frames in part.yaml"),
        "{e}"
    );
}
