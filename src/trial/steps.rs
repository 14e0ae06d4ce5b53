//! One trial as a pipeline of steps: draw the part's start, settle it in the tray, perceive it,
//! plan (goals by IK, the offline plan), record the perception, execute in closed loop, score.
//! Each step returns plain data, or the trial's failed result.

use super::cell::{Arm, Kinematics};
use super::grasp_choice::{checked_plan, pregrasp_opening};
use super::*;

/// How a step ends the trial early: with the trial's (failed) result.
pub(super) type Stop = Box<TrialResult>;

/// The trial's random draws, all from its own seeded stream, in this order.
struct Draw {
    offset: [f64; 2],
    yaw: f64,
    /// Unit normals for the ablation's perception noise (position xyz, rotation axis).
    noise: [f64; 6],
}

fn draw(ctx: &TrialContext<'_>, index: usize) -> Draw {
    let st = &ctx.settings;
    let mut rng = stage_rng(ctx.scenario.file.seed, "trial", index as u64);
    let ox = rng.random_range(-1.0..=1.0) * st.offset_range[0].get() + st.part_offset[0];
    let oy = rng.random_range(-1.0..=1.0) * st.offset_range[1].get() + st.part_offset[1];
    let yaw = rng.random_range(-1.0..=1.0) * st.yaw_range.get();
    let noise = std::array::from_fn(|_| {
        Normal::new(0.0, 1.0)
            .map(|n| n.sample(&mut rng))
            .unwrap_or(0.0)
    });
    let (mut ox, mut oy, mut yaw) = (ox, oy, yaw);
    if let Some(r) = ctx.perturb {
        // Its own stream: the trial's draws above stay what they are.
        let mut p = stage_rng(
            ctx.scenario.file.seed,
            "perturb",
            (index as u64) << 16 | r as u64,
        );
        ox += p.random_range(-5e-4..=5e-4);
        oy += p.random_range(-5e-4..=5e-4);
        yaw += p.random_range(-0.2f64..=0.2).to_radians();
    }
    Draw {
        offset: [ox, oy],
        yaw,
        noise,
    }
}

/// The cell with the part placed and settled, the arm holding home with the gripper open.
struct Settled {
    world: World,
    part_rest: Isometry3<f64>,
    /// x, y, z, yaw of the part at rest.
    start: [f64; 4],
}

fn settle(
    ctx: &TrialContext<'_>,
    index: usize,
    d: &Draw,
    timing: &mut TrialTiming,
) -> Result<Settled, Stop> {
    let tp = Instant::now();
    let drawn = [d.offset[0], d.offset[1], 0.0, d.yaw];
    let fail = |e: &dyn std::fmt::Display| {
        Box::new(failed(
            index,
            drawn,
            FailureReason::PhysicsError,
            e.to_string(),
        ))
    };
    let mut world = World::from_scenario(ctx.scenario).map_err(|e| fail(&e))?;
    world.place_part(d.offset, d.yaw);
    world.hold_position();
    world.set_gripper(GripperCommand::Open);
    world.run_for(0.3).map_err(|e| fail(&e))?;
    world.time = 0.0;
    let part_rest = world.part_pose().unwrap_or_else(Isometry3::identity);
    let v = part_rest.translation.vector;
    let start = [v.x, v.y, v.z, part_rest.rotation.euler_angles().2];
    timing.physics_s += tp.elapsed().as_secs_f64();
    Ok(Settled {
        world,
        part_rest,
        start,
    })
}

/// What the camera saw and what the estimator made of it.
pub(super) struct Perceived {
    pub image: Image,
    pub world_from_part_est: Isometry3<f64>,
    pub pose_error: PoseErrorMetrics,
}

/// The estimate of the part's pose from the camera's image, which the net sees rectified to the
/// pinhole K (the camera's own when it has no distortion); the rectified image.
fn estimate(
    ctx: &mut TrialContext<'_>,
    image: &Image,
    camera_from_part_true: &Isometry3<f64>,
) -> (Result<crate::pose::Estimate, PoseError>, Image) {
    let rectified = Image {
        rgb: ctx.camera.rectify(image.rgb.clone()),
        ..*image
    };
    let estimate = match &mut ctx.estimator {
        // The oracle reads the truth from the scene it was rendered from.
        Estimator::Oracle => Ok(crate::pose::Estimate::exact(*camera_from_part_true)),
        Estimator::Net(e) => e.estimate(&rectified, &ctx.k),
    };
    (estimate, rectified)
}

pub(super) fn perceive(
    ctx: &mut TrialContext<'_>,
    index: usize,
    part_rest: &Isometry3<f64>,
    start: [f64; 4],
    noise: &[f64; 6],
    timing: &mut TrialTiming,
    trace: &mut Trace,
) -> Result<Perceived, Stop> {
    let tr = Instant::now();
    let frame = ctx.camera.capture(part_rest).map_err(|e| {
        Box::new(failed(
            index,
            start,
            FailureReason::Perception,
            format!("camera: {e}"),
        ))
    })?;
    timing.render_s = tr.elapsed().as_secs_f64();
    let cam = ctx.camera.world_from_camera();
    let camera_from_part_true = cam.inverse() * part_rest;
    let image = Image {
        width: frame.width,
        height: frame.height,
        rgb: frame.rgb,
    };
    let ti = Instant::now();
    let (estimate, rectified) = estimate(ctx, &image, &camera_from_part_true);
    timing.inference_s = ti.elapsed().as_secs_f64();
    let pts = crate::pose::metrics::model_points(&ctx.part.mesh, 300);
    let project = |pose: &Isometry3<f64>| -> Vec<[f32; 2]> {
        pts.iter()
            .step_by(3)
            .filter_map(|p| ctx.k.project(&(pose * p)))
            .map(|(u, v)| [u as f32, v as f32])
            .collect()
    };
    trace.true_px = project(&camera_from_part_true);
    if ctx.rerun {
        trace.image = Some((rectified.width, rectified.height, rectified.rgb));
    }
    let visible = frame.ids.iter().filter(|&&i| i == PART_ID).count();
    let est = estimate.map_err(|e| {
        let message = match e {
            PoseError::NotFound(m) => format!("{m} ({visible} part pixels visible)"),
            e => e.to_string(),
        };
        Box::new(failed(index, start, FailureReason::Perception, message))
    })?;
    timing.inference_stages = est.times;
    // Ablation noise is applied in the world frame; without it the estimate is used as it is.
    let camera_from_part_est = match with_ablation_noise(&ctx.settings, &(cam * est.pose), noise) {
        Some(w) => cam.inverse() * w,
        None => est.pose,
    };
    trace.est_px = project(&camera_from_part_est);
    let world_from_part_est = cam * camera_from_part_est;
    trace.est_pose = Some(world_from_part_est);
    let pose_error = PoseErrorMetrics {
        translation_m: (world_from_part_est.translation.vector - part_rest.translation.vector)
            .norm(),
        rotation_rad: rotation_error(
            &world_from_part_est.rotation,
            &part_rest.rotation,
            &ctx.part.symmetry,
        ),
        add_s_m: add_s(&pts, &world_from_part_est, part_rest),
    };
    Ok(Perceived {
        image,
        world_from_part_est,
        pose_error,
    })
}

/// The estimate moved by the ablation's perception noise (world frame); None without noise.
fn with_ablation_noise(
    st: &TrialsConfig,
    world_from_part: &Isometry3<f64>,
    n: &[f64; 6],
) -> Option<Isometry3<f64>> {
    let (pos, rot) = (
        st.perception_noise.position.get(),
        st.perception_noise.rotation.get(),
    );
    if pos <= 0.0 && rot <= 0.0 {
        return None;
    }
    let dp = Vector3::new(n[0], n[1], n[2]) * pos;
    let axis = Vector3::new(n[3], n[4], n[5]);
    let dr = if axis.norm() > 1e-9 {
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), rot * axis.norm() / 3f64.sqrt())
    } else {
        UnitQuaternion::identity()
    };
    Some(Isometry3::from_parts(
        Translation3::from(world_from_part.translation.vector + dp),
        dr * world_from_part.rotation,
    ))
}

/// The support-plane prior: the estimate slid along its camera ray onto the tray floor.
fn on_support_plane(camera: &Vector3<f64>, estimate: &Vector3<f64>, floor_z: f64) -> Vector3<f64> {
    let d = estimate - camera;
    if d.z.abs() > 1e-6 {
        let t = (floor_z - camera.z) / d.z;
        if t > 0.0 {
            return camera + d * t;
        }
    }
    *estimate
}

/// The joint goals of every sub-task: the taught waypoints in the estimated part frame (turned
/// to grasp yaw `gy`), by IK from the demonstrated configuration at each waypoint.
pub(super) fn solve_goals<W: Arm + Kinematics>(
    ctx: &TrialContext<'_>,
    world: &W,
    (gy, part_from_grasp): (f64, &Isometry3<f64>),
    grasp_position: &Vector3<f64>,
) -> Result<Vec<Vec<f64>>, (FailureReason, String)> {
    let f = &ctx.scenario.file;
    let part_frame = Isometry3::from_parts(
        Translation3::from(*grasp_position),
        UnitQuaternion::from_euler_angles(0.0, 0.0, gy),
    );
    let place_frame = crate::world::place_frame(&f.cell);
    let waypoints = resolve_waypoints(
        &f.teaching.waypoints,
        &part_frame,
        &place_frame,
        part_from_grasp,
    );
    if waypoints.len() != ctx.skill.segments.len() {
        return Err((
            FailureReason::Unreachable,
            format!(
                "the skill has {} segments but the scenario {} waypoints: refit the skill",
                ctx.skill.segments.len(),
                waypoints.len()
            ),
        ));
    }
    let mut goals = Vec::with_capacity(waypoints.len());
    let mut q_prev = world.arm_positions();
    for (w, segment) in waypoints.iter().zip(&ctx.skill.segments) {
        // Seeded at the demonstrated configuration of this waypoint: the solution nearest it
        // (a redundant arm keeps the taught elbow), so the DMP keeps the taught shape.
        let demo = &segment.dmp.g_demo;
        let seed = if demo.len() == q_prev.len() {
            demo
        } else {
            &q_prev
        };
        let q = world.solve_ik(&w.pose, seed).map_err(|e| {
            let p = w.pose.translation.vector;
            (
                FailureReason::Unreachable,
                format!(
                    "no IK solution for `{}` at ({:.3}, {:.3}, {:.3}) m: {e}",
                    w.spec.subtask, p.x, p.y, p.z
                ),
            )
        })?;
        q_prev = q.clone();
        goals.push(q);
    }
    Ok(goals)
}

/// Opens the trial's MCAP and writes what was perceived and planned.
fn record_perception(
    ctx: &TrialContext<'_>,
    index: usize,
    s: &Settled,
    p: &Perceived,
    plan: Option<&crate::dmp::SkillPlan>,
    trace: &mut Trace,
) -> Result<Option<McapRecorder>, String> {
    let Some(d) = &ctx.mcap_dir else {
        return Ok(None);
    };
    let mut m = open_trial_mcap(&d.join(format!("trial_{index}.mcap")), ctx, index)
        .map_err(|e| trace.record_failed(e))?;
    if let Err(e) = write_perception(
        &mut m,
        ctx,
        &p.image,
        &ctx.camera.world_from_camera(),
        &s.part_rest,
        &p.world_from_part_est,
        plan,
        &s.world,
    ) {
        trace.record_failed(e);
    }
    Ok(Some(m))
}

/// Grasp and place success from the part's final pose, and the failure reason: the
/// execution's own, else what the motion shows, and perception's when a miss followed a poor
/// estimate.
pub(super) fn score(
    ctx: &TrialContext<'_>,
    final_pose: &Isometry3<f64>,
    outcome: Result<(), (FailureReason, String)>,
    pose_error: &PoseErrorMetrics,
    result: &mut TrialResult,
) {
    let f = &ctx.scenario.file;
    let st = &ctx.settings;
    let place = &f.cell.place_target;
    let fp = final_pose.translation.vector;
    let place_err = ((fp.x - place.xy[0]).powi(2) + (fp.y - place.xy[1]).powi(2)).sqrt();
    let tilt = (final_pose.rotation * Vector3::z())
        .dot(&Vector3::z())
        .clamp(-1.0, 1.0)
        .acos();
    result.place_error_m = Some(place_err);
    result.place_tilt_rad = Some(tilt);
    result.place_success = result.grasp_success
        && place_err <= st.place_tolerance.position.get()
        && tilt <= st.place_tolerance.tilt.get()
        && fp.z < f.cell.table.top_z + 0.02;
    if let Err((reason, message)) = outcome {
        result.failure = Some(reason);
        result.message = Some(message);
    } else if !result.grasp_success {
        let reason = if result.max_lift_m >= st.lift_threshold.get() {
            FailureReason::Dropped
        } else {
            FailureReason::GraspSlipped
        };
        result.failure = Some(reason);
        result.message = Some(format!(
            "part lifted {:.1} mm at most",
            result.max_lift_m * 1e3
        ));
    } else if !result.place_success {
        result.failure = Some(FailureReason::Misplaced);
        result.message = Some(format!(
            "placed {:.1} mm from the target, tilted {:.1}°",
            place_err * 1e3,
            tilt.to_degrees()
        ));
    }
    blame_perception(result, pose_error);
    result.outcome = if result.failure.is_none() {
        Outcome::Pass
    } else {
        Outcome::Fail
    };
}

/// A miss that follows a grasp-pose error over 5 mm is perception's fault.
fn blame_perception(result: &mut TrialResult, pose_error: &PoseErrorMetrics) {
    let used_error = result
        .grasp_pose_error_m
        .unwrap_or(pose_error.translation_m);
    if matches!(
        result.failure,
        Some(
            FailureReason::GraspSlipped
                | FailureReason::Dropped
                | FailureReason::Misplaced
                | FailureReason::Timeout
        )
    ) && used_error > 0.005
    {
        result.message = Some(format!(
            "{} after a {:.1} mm error in the grasp pose: {}",
            result.failure.map(|r| r.as_str()).unwrap_or(""),
            used_error * 1e3,
            result.message.clone().unwrap_or_default()
        ));
        result.failure = Some(FailureReason::Perception);
    }
}

/// Writes the score and closes the trial's MCAP.
fn record_score(
    mut m: McapRecorder,
    index: usize,
    time: f64,
    result: &TrialResult,
    trace: &mut Trace,
) {
    let score = serde_json::json!({
        "timestamp": Time::from_secs(time), "trial": index, "outcome": result.outcome.as_str(), "failure": result.failure.map(|r| r.as_str()),
        "grasp_success": result.grasp_success, "place_success": result.place_success,
        "details": { "pose_error": result.pose_error, "max_lift_m": result.max_lift_m, "place_error_m": result.place_error_m, "cycle_time_s": result.cycle_time_s, "collisions": result.collisions, "peak_contact_force_n": result.peak_contact_force_n }
    });
    if let Err(e) = m
        .write(topics::SCORE, time, &score)
        .and_then(|()| m.finish())
    {
        trace.record_failed(e);
    }
}

/// The offline plan from the arm's state through `goals` (for the recording: planned against
/// executed), with the tool's planned path in the trace.
pub(super) fn offline_plan<W: Arm + Kinematics>(
    ctx: &TrialContext<'_>,
    world: &W,
    goals: &[Vec<f64>],
) -> Result<crate::dmp::SkillPlan, crate::dmp::DmpError> {
    let (q0, qd0) = (world.arm_positions(), world.arm_velocities());
    let time_scale = ctx.settings.time_scale.get();
    ctx.skill.plan(&q0, &qd0, goals, time_scale, 0.02, 1e-3)
}

/// The plan's first predicted contact with the cell as the trial's failure: the part (at
/// `part_at`) counts until the segment after `close` (the waypoint whose gripper closes), and
/// the fingers sweep their stroke where the gripper acts (the end of its waypoint's segment).
pub(super) fn predicted_collision<W: Kinematics>(
    ctx: &TrialContext<'_>,
    world: &W,
    plan: &crate::dmp::SkillPlan,
    close: Option<usize>,
    part_at: &Isometry3<f64>,
) -> Option<(FailureReason, String)> {
    let waypoints = &ctx.scenario.file.teaching.waypoints;
    let n = plan.y.len();
    let part_until = close.map_or(n, |c| plan.segment.iter().position(|&s| s > c).unwrap_or(n));
    let actions: Vec<usize> = (0..n)
        .filter(|&k| {
            let seg = plan.segment[k];
            waypoints[seg].gripper.is_some() && plan.segment.get(k + 1) != Some(&seg)
        })
        .collect();
    let c = world.predict_contact(&plan.y, part_until, &actions, part_at)?;
    let segment = &ctx.skill.segments[plan.segment[c.sample].min(ctx.skill.segments.len() - 1)];
    Some((
        FailureReason::CollisionPredicted,
        format!(
            "the plan runs {} into the {} during `{}` (t = {:.2} s, {:.1} mm clear)",
            c.link,
            c.obstacle,
            segment.name,
            plan.t[c.sample],
            c.clearance_m * 1e3
        ),
    ))
}

/// The tool's path along a plan (empty without one).
fn planned_path<W: Kinematics>(world: &W, plan: Option<&crate::dmp::SkillPlan>) -> Vec<[f32; 3]> {
    plan.map(|p| {
        p.y.iter()
            .map(|q| to3(&world.ee_pose_at(q).translation.vector))
            .collect()
    })
    .unwrap_or_default()
}

/// [`checked_plan`]; when every plan at the scenario's opening is refused, again with the
/// fingers opened only as wide as the grasps need (they close to it as the arm moves).
fn plan_with_fallback_opening(
    ctx: &TrialContext<'_>,
    world: &mut World,
    p: &Perceived,
    grasp_position: &Vector3<f64>,
    result: &mut TrialResult,
) -> Result<super::grasp_choice::CheckedPlan, (FailureReason, String)> {
    let est = &p.world_from_part_est;
    let checked = checked_plan(ctx, world, est, grasp_position, result);
    match (&checked, pregrasp_opening(ctx)) {
        (Err((FailureReason::CollisionPredicted, _)), Some(width))
            if width < world.gripper_opening() =>
        {
            world.limit_opening(width);
            checked_plan(ctx, world, est, grasp_position, result)
        }
        _ => checked,
    }
}

/// The trial: the steps in order; a step that fails ends it with its result.
pub(super) fn trial_steps(
    ctx: &mut TrialContext<'_>,
    index: usize,
    timing: &mut TrialTiming,
    trace: &mut Trace,
) -> Result<TrialResult, Stop> {
    let d = draw(ctx, index);
    let mut s = settle(ctx, index, &d, timing)?;
    let p = perceive(ctx, index, &s.part_rest, s.start, &d.noise, timing, trace)?;
    let raw_pos = p.world_from_part_est.translation.vector;
    let mut result = TrialResult::new(index, s.start);
    result.estimated_position = Some([raw_pos.x, raw_pos.y, raw_pos.z]);
    result.pose_error = Some(p.pose_error);
    let grasp_position = if ctx.settings.rest_on_plane {
        let camera = ctx.camera.world_from_camera().translation.vector;
        on_support_plane(&camera, &raw_pos, s.world.cell_floor_z())
    } else {
        raw_pos
    };
    result.grasp_pose_error_m = Some((grasp_position - s.part_rest.translation.vector).norm());
    let checked = plan_with_fallback_opening(ctx, &mut s.world, &p, &grasp_position, &mut result);
    let (goals, plan) = match checked {
        Ok(g) => g,
        Err((reason, message)) => {
            result.failure = Some(reason);
            result.message = Some(message);
            return Err(Box::new(result));
        }
    };
    trace.planned_path = planned_path(&s.world, plan.as_ref());
    let trec = Instant::now();
    let mut mcap = match record_perception(ctx, index, &s, &p, plan.as_ref(), trace) {
        Ok(m) => m,
        Err(message) => {
            result.failure = Some(FailureReason::PhysicsError);
            result.message = Some(message);
            return Err(Box::new(result));
        }
    };
    timing.recording_s += trec.elapsed().as_secs_f64();
    let mut exec = Execution {
        world: s.world,
        physics_s: 0.0,
        recording_s: 0.0,
    };
    let outcome = {
        let mut record = mcap.as_mut().map(|m| move |w: &World| write_state(m, w));
        let record = record
            .as_mut()
            .map(|r| r as &mut dyn FnMut(&World) -> Result<(), RecordError>);
        execute(
            ctx,
            &goals,
            &mut exec,
            record,
            &s.part_rest,
            trace,
            &mut result,
        )
    };
    timing.physics_s += exec.physics_s;
    timing.recording_s += exec.recording_s;
    let world = exec.world;
    result.cycle_time_s = world.time;
    let final_pose = world.part_pose().unwrap_or(s.part_rest);
    score(ctx, &final_pose, outcome, &p.pose_error, &mut result);
    if let Some(m) = mcap {
        let t = Instant::now();
        record_score(m, index, world.time, &result, trace);
        timing.recording_s += t.elapsed().as_secs_f64();
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_support_plane_prior_slides_the_estimate_along_its_ray_onto_the_floor() {
        let camera = Vector3::new(0.6, 0.15, 0.22);
        let truth = Vector3::new(0.45, 0.15, 0.01);
        // An estimate 2 cm too far along the camera ray lands back on the floor point.
        let ray = (truth - camera).normalize();
        let far = truth + ray * 0.02;
        let on = on_support_plane(&camera, &far, 0.01);
        assert!((on - truth).norm() < 1e-12, "{on:?}");
        // A ray parallel to the floor, or pointing away from it, keeps the estimate.
        let level = Vector3::new(0.4, 0.15, 0.22);
        assert_eq!(on_support_plane(&camera, &level, 0.01), level);
        let up = Vector3::new(0.5, 0.15, 0.3);
        assert_eq!(on_support_plane(&camera, &up, 0.01), up);
    }

    #[test]
    fn ablation_noise_is_none_without_noise_and_of_the_requested_size_with_it() {
        let mut st: TrialsConfig =
            serde_saphyr::from_str("offset_range: [0.0, 0.0]\n").expect("trials settings");
        let pose = Isometry3::translation(0.4, 0.1, 0.02);
        let n = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        assert!(with_ablation_noise(&st, &pose, &n).is_none());
        st = serde_saphyr::from_str(
            "offset_range: [0.0, 0.0]\nperception_noise: {position: 0.002, rotation: 0.02}\n",
        )
        .expect("trials settings");
        let noisy = with_ablation_noise(&st, &pose, &n).expect("noise");
        let dp = noisy.translation.vector - pose.translation.vector;
        assert!((dp - Vector3::new(0.002, 0.0, 0.0)).norm() < 1e-12);
        // A unit axis of length 1 turns by rotation / √3.
        let angle = noisy.rotation.angle();
        assert!((angle - 0.02 / 3f64.sqrt()).abs() < 1e-12, "{angle}");
    }

    #[test]
    fn a_miss_after_a_poor_estimate_is_blamed_on_perception() {
        let metrics = PoseErrorMetrics {
            translation_m: 0.009,
            rotation_rad: 0.0,
            add_s_m: 0.009,
        };
        let mut r = TrialResult::new(0, [0.0; 4]);
        r.failure = Some(FailureReason::GraspSlipped);
        r.message = Some("part lifted 0.0 mm at most".into());
        r.grasp_pose_error_m = Some(0.008);
        blame_perception(&mut r, &metrics);
        assert_eq!(r.failure, Some(FailureReason::Perception));
        assert!(r.message.as_deref().unwrap_or("").contains("8.0 mm error"));
        // A good estimate leaves the robot's failure as it is; so does an unreachable goal.
        for (failure, error) in [
            (FailureReason::GraspSlipped, 0.001),
            (FailureReason::Unreachable, 0.02),
        ] {
            let mut r = TrialResult::new(0, [0.0; 4]);
            r.failure = Some(failure);
            r.grasp_pose_error_m = Some(error);
            blame_perception(&mut r, &metrics);
            assert_eq!(r.failure, Some(failure));
        }
    }
}
