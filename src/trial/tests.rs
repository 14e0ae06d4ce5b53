//! The trial's steps driven without rapier or wgpu: goals by IK, closed-loop execution and
//! scoring on the kinematic gantry double, perception with a still camera.

use super::doubles::{Gantry, StillCamera};
use super::execute::{Execution, execute, observe};
use super::grasp_choice::checked_plan;
use super::steps::{perceive, score};
use super::*;
use crate::dmp::{DmpParams, Trajectory};

struct Fixture {
    scenario: Scenario,
    part: PartModel,
    part_rest: Isometry3<f64>,
    home: [f64; 3],
}

fn fixture() -> Fixture {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenario = Scenario::load(root.join("scenarios/brass_bushing.yaml")).expect("scenario");
    let part = PartModel::load(&scenario.resolve(&scenario.file.part.model)).expect("part");
    let tray = scenario.file.cell.tray.center_xy;
    Fixture {
        part_rest: Isometry3::translation(tray[0], tray[1], 0.008),
        home: [0.30, 0.0, 0.25],
        scenario,
        part,
    }
}

/// The taught skill of the default scenario as the gantry would have been taught it: each
/// sub-task a minimum-jerk line through the given goals.
fn skill_through(f: &Fixture, goals: &[Vec<f64>]) -> Skill {
    let mut from = f.home.to_vec();
    let segments: Vec<(String, Vec<Trajectory>)> = f
        .scenario
        .file
        .teaching
        .waypoints
        .iter()
        .zip(goals)
        .map(|(w, g)| {
            let n = 101;
            let t: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
            let y = t
                .iter()
                .map(|&s| {
                    let (p, _) = crate::math::minimum_jerk(s, 1.0);
                    from.iter().zip(g).map(|(a, b)| a + (b - a) * p).collect()
                })
                .collect();
            from = g.clone();
            let demo = Trajectory {
                t,
                y,
                ..Default::default()
            };
            (w.subtask.clone(), vec![demo])
        })
        .collect();
    let names = vec!["x".into(), "y".into(), "z".into()];
    Skill::fit(names, &segments, DmpParams::default()).expect("skill")
}

const GRIPPER_AFTER: [&str; 6] = ["open", "close", "close", "close", "open", "open"];

fn context<'a>(
    f: &'a Fixture,
    skill: &'a Skill,
    gripper_after: &'a [String],
    camera: &'a StillCamera,
) -> TrialContext<'a> {
    TrialContext {
        scenario: &f.scenario,
        settings: f.scenario.file.trials.clone().expect("trials"),
        part: &f.part,
        skill,
        gripper_after,
        gripper_at_s: &[],
        camera,
        k: Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).expect("intrinsics"),
        estimator: Estimator::Oracle,
        mcap_dir: None,
        rerun: false,
        perturb: None,
    }
}

fn camera() -> StillCamera {
    StillCamera {
        world_from_camera: Isometry3::translation(0.6, 0.15, 0.3),
        part_pixels: 25,
    }
}

/// The goals of the default scenario's waypoints for the part at `part`, on the gantry.
fn goals_for(f: &Fixture, part: &Isometry3<f64>) -> Vec<Vec<f64>> {
    let placeholder = skill_through(f, &vec![f.home.to_vec(); 6]);
    let (after, cam) = (gripper_after(), camera());
    let ctx = context(f, &placeholder, &after, &cam);
    let gantry = Gantry::new(f.home, f.part_rest);
    let mut result = TrialResult::new(0, [0.0; 4]);
    let (goals, _) =
        checked_plan(&ctx, &gantry, part, &part.translation.vector, &mut result).expect("goals");
    goals
}

#[test]
fn a_plan_that_would_collide_at_every_equivalent_yaw_is_refused_before_it_runs() {
    let f = fixture();
    let placeholder = skill_through(&f, &vec![f.home.to_vec(); 6]);
    let (after, cam) = (gripper_after(), camera());
    let ctx = context(&f, &placeholder, &after, &cam);
    let gantry = Gantry::new(f.home, f.part_rest);
    // A part 5 cm under the floor: the gantry's tool would go below z = 0 at any yaw.
    let sunk = Isometry3::translation(0.45, 0.15, -0.05);
    let mut result = TrialResult::new(0, [0.0; 4]);
    let (reason, message) =
        checked_plan(&ctx, &gantry, &sunk, &sunk.translation.vector, &mut result).unwrap_err();
    assert_eq!(reason, FailureReason::CollisionPredicted);
    assert!(message.contains("tool into the table"), "{message}");
    assert!(
        message.contains("so do the 23 other equivalent grasps"),
        "{message}"
    );
}

#[test]
fn the_motion_check_meets_the_part_upright_where_the_support_plane_puts_it() {
    // A net's estimate tilted 30°: the plan grasps the part upright at the estimate's yaw, and
    // the motion check must check that part, not the tilted one (whose corners met the fingers).
    let f = fixture();
    let placeholder = skill_through(&f, &vec![f.home.to_vec(); 6]);
    let (after, cam) = (gripper_after(), camera());
    let ctx = context(&f, &placeholder, &after, &cam);
    let gantry = Gantry::new(f.home, f.part_rest);
    let tilted = Isometry3::from_parts(
        Translation3::new(0.45, 0.15, 0.01),
        UnitQuaternion::from_euler_angles(0.5, 0.0, 0.7),
    );
    let mut result = TrialResult::new(0, [0.0; 4]);
    checked_plan(
        &ctx,
        &gantry,
        &tilted,
        &tilted.translation.vector,
        &mut result,
    )
    .expect("plan");
    let checked = gantry.checked_part.get().expect("a motion check");
    let up = checked.rotation * Vector3::z();
    assert!(up.z > 1.0 - 1e-9, "checked tilted: {up:?}");
    let yaw = checked.rotation.euler_angles().2;
    assert!(
        (yaw - tilted.rotation.euler_angles().2).abs() < 1e-9,
        "yaw {yaw}"
    );
}

#[test]
fn equivalent_grasp_yaws_come_nearest_the_demonstration_first() {
    use std::f64::consts::PI;
    let axis = Unit::new_normalize(Vector3::z());
    let turned = grasp_yaws(1.0, 0.2, &Symmetry::Continuous { axis });
    assert_eq!(turned.len(), 24);
    assert_eq!(turned[0], 0.2);
    assert!(
        turned
            .windows(2)
            .all(|w| (w[0] - 0.2).abs() <= (w[1] - 0.2).abs() + 1e-12)
    );
    let hex = grasp_yaws(1.0, 0.0, &Symmetry::Discrete { axis, order: 6 });
    assert_eq!(hex.len(), 6);
    // The estimate's yaw 1.0 less one 60° step lies nearest the demonstration; the estimate's
    // own comes next.
    assert!((hex[0] - (1.0 - PI / 3.0)).abs() < 1e-9, "{hex:?}");
    assert!((hex[1] - 1.0).abs() < 1e-9, "{hex:?}");
    assert_eq!(grasp_yaws(1.0, 0.0, &Symmetry::None), vec![1.0]);
}

fn gripper_after() -> Vec<String> {
    GRIPPER_AFTER.iter().map(|s| s.to_string()).collect()
}

/// Executes the default task on a gantry and scores it.
fn run_on(f: &Fixture, gantry: Gantry) -> (TrialResult, Result<(), (FailureReason, String)>) {
    let goals = goals_for(f, &f.part_rest);
    let skill = skill_through(f, &goals);
    let (after, cam) = (gripper_after(), camera());
    let ctx = context(f, &skill, &after, &cam);
    let mut exec = Execution {
        world: gantry,
        physics_s: 0.0,
        recording_s: 0.0,
    };
    let mut trace = Trace::default();
    let mut result = TrialResult::new(0, [0.0; 4]);
    let outcome = execute(
        &ctx,
        &goals,
        &mut exec,
        None,
        &f.part_rest,
        &mut trace,
        &mut result,
    );
    let exact = PoseErrorMetrics {
        translation_m: 0.0,
        rotation_rad: 0.0,
        add_s_m: 0.0,
    };
    let final_pose = exec.world.part;
    score(&ctx, &final_pose, outcome.clone(), &exact, &mut result);
    (result, outcome)
}

#[test]
fn a_taught_pick_and_place_grasps_carries_and_places_the_part() {
    let f = fixture();
    let (r, outcome) = run_on(&f, Gantry::new(f.home, f.part_rest));
    assert_eq!(outcome, Ok(()));
    assert_eq!(r.outcome, Outcome::Pass, "{r:?}");
    assert!(r.grasp_success && r.place_success);
    // Lifted by the lift waypoint's height above the grasp (0.12 − 0.024 m).
    assert!((r.max_lift_m - 0.096).abs() < 2e-3, "{}", r.max_lift_m);
    assert!(r.place_error_m.expect("placed") < 2e-3);
    assert!(r.collisions.is_empty());
}

#[test]
fn an_arm_that_does_not_follow_its_plan_times_out_in_the_first_sub_task() {
    let f = fixture();
    let mut gantry = Gantry::new(f.home, f.part_rest);
    gantry.stuck = true;
    let (r, outcome) = run_on(&f, gantry);
    let (reason, message) = outcome.expect_err("a stuck arm cannot finish");
    assert_eq!(reason, FailureReason::Timeout);
    assert!(message.contains("`approach`"), "{message}");
    assert_eq!(r.failure, Some(FailureReason::Timeout));
    assert_eq!(r.outcome, Outcome::Fail);
}

#[test]
fn fingers_that_close_on_nothing_are_a_slipped_grasp_and_nothing_is_placed() {
    let f = fixture();
    let mut gantry = Gantry::new(f.home, f.part_rest);
    gantry.slips = true;
    let (r, outcome) = run_on(&f, gantry);
    assert_eq!(outcome, Ok(()));
    assert_eq!(r.failure, Some(FailureReason::GraspSlipped), "{r:?}");
    assert!(!r.grasp_success && !r.place_success);
    assert!(r.max_lift_m < 1e-9);
}

#[test]
fn moving_the_part_moves_the_part_frame_goals_and_not_the_place_frame_goals() {
    let f = fixture();
    let base = goals_for(&f, &f.part_rest);
    let shift = Vector3::new(0.02, -0.01, 0.0);
    let moved = goals_for(&f, &(Translation3::from(shift) * f.part_rest));
    for (i, w) in f.scenario.file.teaching.waypoints.iter().enumerate() {
        let d = Vector3::from_iterator(moved[i].iter().zip(&base[i]).map(|(a, b)| a - b));
        let expected = match w.frame {
            crate::scenario::WaypointFrame::Place | crate::scenario::WaypointFrame::PlaceGrasp => {
                Vector3::zeros()
            }
            _ => shift,
        };
        assert!((d - expected).norm() < 1e-12, "`{}` moved {d:?}", w.subtask);
    }
}

#[test]
fn contact_with_the_tray_is_a_collision_and_contact_with_the_part_is_not() {
    let f = fixture();
    let mut gantry = Gantry::new(f.home, f.part_rest);
    gantry.contacts = vec![
        ("finger".into(), "part".into(), 1.0),
        ("tray".into(), "finger".into(), 0.002),
        ("part".into(), "table".into(), 5.0),
    ];
    let mut r = TrialResult::new(0, [0.0; 4]);
    observe(&gantry, 0.008, &["finger".to_string()], &mut r);
    observe(&gantry, 0.008, &["finger".to_string()], &mut r);
    assert_eq!(r.collisions, vec!["finger-tray".to_string()]);
    assert!((r.peak_contact_force_n - 0.002 / gantry.dt).abs() < 1e-12);
}

/// An estimator that never finds the part.
struct Blind;

impl PoseEstimator for Blind {
    fn name(&self) -> &str {
        "blind"
    }
    fn estimate(&mut self, _: &Image, _: &Intrinsics) -> Result<crate::pose::Estimate, PoseError> {
        Err(PoseError::NotFound("no foreground".into()))
    }
}

#[test]
fn the_oracle_reads_the_scene_and_an_estimator_that_finds_nothing_fails_perception() {
    let f = fixture();
    let skill = skill_through(&f, &vec![f.home.to_vec(); 6]);
    let (after, cam) = (gripper_after(), camera());
    let mut ctx = context(&f, &skill, &after, &cam);
    let (mut timing, mut trace) = (TrialTiming::default(), Trace::default());
    let start = [0.45, 0.15, 0.008, 0.0];
    let p = perceive(
        &mut ctx,
        3,
        &f.part_rest,
        start,
        &[0.0; 6],
        &mut timing,
        &mut trace,
    )
    .unwrap_or_else(|r| panic!("the oracle failed: {r:?}"));
    assert!(
        (p.world_from_part_est.translation.vector - f.part_rest.translation.vector).norm() < 1e-12
    );
    assert!(p.pose_error.translation_m < 1e-12 && p.pose_error.add_s_m < 1e-12);
    let mut blind = Blind;
    ctx.estimator = Estimator::Net(&mut blind);
    let r = perceive(
        &mut ctx,
        3,
        &f.part_rest,
        start,
        &[0.0; 6],
        &mut timing,
        &mut trace,
    )
    .err()
    .expect("nothing found");
    assert_eq!(r.failure, Some(FailureReason::Perception));
    let m = r.message.unwrap_or_default();
    assert!(
        m.contains("no foreground") && m.contains("(25 part pixels visible)"),
        "{m}"
    );
}

#[test]
fn a_task_taught_at_the_grasp_falls_back_to_the_parts_next_grasp_when_the_first_would_collide() {
    use crate::scenario::WaypointFrame;
    let mut f = fixture();
    // The default task re-taught at the grasp, and a first grasp 10 cm under the part's base:
    // the gantry's tool would go below the table there at every yaw.
    let declared = f.part.grasps[0].clone();
    for w in &mut f.scenario.file.teaching.waypoints {
        w.frame = match w.frame {
            WaypointFrame::Part => WaypointFrame::Grasp,
            WaypointFrame::Place => WaypointFrame::PlaceGrasp,
            other => other,
        };
        w.position[2] -= declared.part_from_tcp.translation.vector.z;
    }
    let mut sunk = declared.clone();
    sunk.name = "under_the_part".into();
    sunk.part_from_tcp.translation.vector.z = -0.1;
    f.part.grasps = vec![sunk, declared.clone()];
    let placeholder = skill_through(&f, &vec![f.home.to_vec(); 6]);
    let (after, cam) = (gripper_after(), camera());
    let ctx = context(&f, &placeholder, &after, &cam);
    let gantry = Gantry::new(f.home, f.part_rest);
    let mut result = TrialResult::new(0, [0.0; 4]);
    let part = f.part_rest;
    checked_plan(&ctx, &gantry, &part, &part.translation.vector, &mut result).expect("a plan");
    assert_eq!(result.grasp_used.as_deref(), Some(declared.name.as_str()));
    // The part's first grasp alone: refused, naming every grasp and yaw it tried.
    f.part.grasps.truncate(1);
    let ctx = context(&f, &placeholder, &after, &cam);
    let (reason, message) =
        checked_plan(&ctx, &gantry, &part, &part.translation.vector, &mut result).unwrap_err();
    assert_eq!(reason, FailureReason::CollisionPredicted);
    assert!(
        message.contains("so do the 23 other equivalent grasps"),
        "{message}"
    );
}
