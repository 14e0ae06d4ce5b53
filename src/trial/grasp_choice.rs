//! Which grasp a trial takes and how wide it opens the gripper for it: the part's grasps (best
//! first) at each of their equivalent yaws (nearest the demonstration first), the first whose
//! planned motion the motion check passes.

use super::cell::{Arm, Kinematics};
use super::steps::{offline_plan, predicted_collision, solve_goals};
use super::*;
use crate::scenario::{GripperAction, WaypointFrame};

/// Clearance per side between an open finger and the part it is about to grasp (m): the
/// synthesis's 2 mm for the part to fit, the DMP's ±2 mm of lateral arrival, and the motion
/// check's 1 mm to the part.
pub const PREGRASP_CLEARANCE_M: f64 = 0.005;

/// How wide a trial opens the gripper when every plan at the scenario's `open_position` is
/// refused: for a task taught at the grasp whose candidate grasps (the first
/// [`MAX_GRASPS_TRIED`]) all know the part's width between the pads, the widest of them and
/// [`PREGRASP_CLEARANCE_M`] either side (a 3 mm plate's fingers then pass a tray wall its 40 mm
/// opening would touch); otherwise None. Only then: the Panda's fingers, opened to a nut's
/// width, came within the part's 1 mm margin in 15 of 50 plans that its full opening passes.
pub(super) fn pregrasp_opening(ctx: &TrialContext<'_>) -> Option<f64> {
    let widths: Option<Vec<f64>> = (ctx.part.grasps.iter().take(MAX_GRASPS_TRIED))
        .map(|g| g.quality.as_ref().map(|q| q.width_m))
        .collect();
    let widest = widths?.into_iter().reduce(f64::max)?;
    taught_at_grasp(ctx).then_some(widest + 2.0 * PREGRASP_CLEARANCE_M)
}

/// Whether the task was taught at the grasp (any waypoint in `grasp` or `place_grasp`
/// frames): then it can use any of the part's grasps; one taught in the part's frame has only
/// its own.
fn taught_at_grasp(ctx: &TrialContext<'_>) -> bool {
    (ctx.scenario.file.teaching.waypoints.iter())
        .any(|w| matches!(w.frame, WaypointFrame::Grasp | WaypointFrame::PlaceGrasp))
}

/// The joint goals of the sub-tasks and the offline plan through them (None: not planned).
pub(super) type CheckedPlan = (Vec<Vec<f64>>, Option<crate::dmp::SkillPlan>);

/// At most this many of the part's grasps are planned for before a trial gives up (each with
/// every equivalent yaw).
pub(super) const MAX_GRASPS_TRIED: usize = 4;

/// Goals and plan checked before execution: among the part's equivalent grasp yaws (nearest
/// the demonstration first), and for a task taught at the grasp among its first
/// [`MAX_GRASPS_TRIED`] grasps, the first whose planned path keeps every link clear of the cell.
/// Err: no yaw has an IK solution (`unreachable`) or every plan collides
/// (`collision_predicted`, naming the link and the obstacle of the demonstrated yaw's plan).
pub(super) fn checked_plan<W: Arm + Kinematics>(
    ctx: &TrialContext<'_>,
    world: &W,
    world_from_part_est: &Isometry3<f64>,
    grasp_position: &Vector3<f64>,
    result: &mut TrialResult,
) -> Result<CheckedPlan, (FailureReason, String)> {
    let demo_yaw = ctx.scenario.file.part.teach_placement.yaw;
    let est_yaw = world_from_part_est.rotation.euler_angles().2;
    let yaws = grasp_yaws(est_yaw, demo_yaw, &ctx.part.symmetry);
    let waypoints = &ctx.scenario.file.teaching.waypoints;
    let close = (waypoints.iter()).position(|w| w.gripper == Some(GripperAction::Close));
    // The part as the plan grasps it: with the support-plane prior, upright at the estimate's
    // yaw (the estimate's tilt, up to 40° from the net, is not the part's: checked tilted, a
    // nut's corners met the fingers that its plan, upright, passes).
    let rotation = match ctx.settings.rest_on_plane {
        true => UnitQuaternion::from_euler_angles(0.0, 0.0, est_yaw),
        false => world_from_part_est.rotation,
    };
    let part_at = Isometry3::from_parts(Translation3::from(*grasp_position), rotation);
    // Best first.
    let grasps: Vec<(Option<&str>, Isometry3<f64>)> = match taught_at_grasp(ctx) {
        true => (ctx.part.grasps.iter().take(MAX_GRASPS_TRIED).enumerate())
            .map(|(i, g)| ((i > 0).then_some(g.name.as_str()), g.part_from_tcp))
            .collect(),
        false => vec![(None, ctx.part.part_from_grasp())],
    };
    let candidates = grasps
        .iter()
        .flat_map(|g| yaws.iter().map(move |&y| (g, y)));
    let mut first_failure = None;
    let mut tried = 0;
    for ((name, part_from_grasp), yaw) in candidates {
        tried += 1;
        let goals = match solve_goals(ctx, world, (yaw, part_from_grasp), grasp_position) {
            Ok(g) => g,
            Err(e) => {
                tracing::debug!("grasp yaw {yaw:.3}: {}", e.1);
                first_failure.get_or_insert(e);
                continue;
            }
        };
        let plan = match offline_plan(ctx, world, &goals) {
            Ok(plan) => plan,
            Err(e) => {
                tracing::warn!("no offline plan ({e}): the motion is not checked before it runs");
                return Ok((goals, None));
            }
        };
        match predicted_collision(ctx, world, &plan, close, &part_at) {
            None => {
                if yaw != demo_yaw {
                    result.grasp_turned_rad = Some(yaw - demo_yaw);
                }
                result.grasp_used = name.map(str::to_string);
                return Ok((goals, Some(plan)));
            }
            Some(failure) => {
                tracing::debug!("grasp yaw {yaw:.3}: {}", failure.1);
                first_failure.get_or_insert(failure);
            }
        }
    }
    let (reason, message) =
        first_failure.unwrap_or((FailureReason::Unreachable, "no grasp yaw".into()));
    let message = if tried > 1 {
        format!("{message}; so do the {} other equivalent grasps", tried - 1)
    } else {
        message
    };
    Err((reason, message))
}
