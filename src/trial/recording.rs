//! What a trial records: its MCAP (scene, camera image and calibration, perception, plan, joint
//! states and tf at the recording rate, score) and its part of the run's rerun recording.

use super::*;

/// Creates `trial_<k>.mcap` with its channels and the trial's static records.
pub(super) fn open_trial_mcap(
    path: &Path,
    ctx: &TrialContext<'_>,
    index: usize,
) -> Result<McapRecorder, RecordError> {
    let mut m = McapRecorder::create(path)?;
    for (topic, schema) in [
        (topics::JOINT_STATES, "simrig.JointState"),
        (topics::EE_POSE, "foxglove.PoseInFrame"),
        (topics::GRIPPER, "simrig.GripperState"),
        (topics::TF, "foxglove.FrameTransforms"),
        (topics::CAMERA_IMAGE, "foxglove.CompressedImage"),
        (topics::CAMERA_INFO, "foxglove.CameraCalibration"),
        (topics::PART_ESTIMATED, "foxglove.PoseInFrame"),
        (topics::PART_TRUE, "foxglove.PoseInFrame"),
        (topics::PLAN, "simrig.Plan"),
        (topics::SCORE, "simrig.TrialScore"),
    ] {
        m.add_channel(topic, schema)?;
    }
    let mut meta = BTreeMap::new();
    meta.insert("scenario".into(), ctx.scenario.file.name.clone());
    meta.insert("scenario_hash".into(), ctx.scenario.hash.clone());
    meta.insert("seed".into(), ctx.scenario.file.seed.to_string());
    meta.insert("trial".into(), index.to_string());
    meta.insert("perception".into(), ctx.estimator.name().to_string());
    meta.insert("simrig_version".into(), crate::VERSION.into());
    m.metadata("simrig", meta)?;
    Ok(m)
}

/// The trial's perception: the camera image and calibration, the true and estimated part
/// poses, the camera's frame, and the plan.
#[allow(clippy::too_many_arguments)]
pub(super) fn write_perception(
    m: &mut McapRecorder,
    ctx: &TrialContext<'_>,
    frame: &Image,
    cam: &Isometry3<f64>,
    truth: &Isometry3<f64>,
    est: &Isometry3<f64>,
    plan: Option<&crate::dmp::SkillPlan>,
    world: &World,
) -> Result<(), RecordError> {
    write_camera(m, frame, &ctx.k, &ctx.camera.distortion())?;
    let stamp = Time::from_secs(0.0);
    for (topic, pose) in [(topics::PART_TRUE, truth), (topics::PART_ESTIMATED, est)] {
        let msg = PoseInFrame {
            timestamp: stamp,
            frame_id: "world".into(),
            pose: PoseMsg::from_iso(pose),
        };
        m.write(topic, 0.0, &msg)?;
    }
    let c = PoseMsg::from_iso(cam);
    m.write(
        topics::TF,
        0.0,
        &FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: stamp,
                parent_frame_id: "world".into(),
                child_frame_id: "camera".into(),
                translation: c.position,
                rotation: c.orientation,
            }],
        },
    )?;
    if let Some(p) = plan {
        write_plan(m, ctx, p, world)?;
    }
    Ok(())
}

/// The camera image (JPEG) as the camera gave it, and its calibration with the lens's `D`.
fn write_camera(
    m: &mut McapRecorder,
    frame: &Image,
    k: &Intrinsics,
    d: &crate::camera::Distortion,
) -> Result<(), RecordError> {
    let stamp = Time::from_secs(0.0);
    let mut jpeg = Vec::new();
    let enc = jpeg_encoder::Encoder::new(&mut jpeg, 90);
    enc.encode(
        &frame.rgb,
        frame.width as u16,
        frame.height as u16,
        jpeg_encoder::ColorType::Rgb,
    )
    .map_err(|e| RecordError::Mcap {
        path: PathBuf::from("camera image"),
        message: e.to_string(),
    })?;
    m.write(
        topics::CAMERA_IMAGE,
        0.0,
        &CompressedImageMsg {
            timestamp: stamp,
            frame_id: "camera".into(),
            data: base64(&jpeg),
            format: "jpeg".into(),
        },
    )?;
    m.write(
        topics::CAMERA_INFO,
        0.0,
        &CameraCalibrationMsg {
            timestamp: stamp,
            frame_id: "camera".into(),
            width: k.width,
            height: k.height,
            distortion_model: "plumb_bob".into(),
            D: d.coefficients().to_vec(),
            K: vec![k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            R: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            P: vec![
                k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        },
    )
}

/// The offline plan: joint positions and the tool's path, every second sample.
fn write_plan(
    m: &mut McapRecorder,
    ctx: &TrialContext<'_>,
    p: &crate::dmp::SkillPlan,
    world: &World,
) -> Result<(), RecordError> {
    let every = 2;
    let ee: Vec<Vec3> =
        p.y.iter()
            .step_by(every)
            .map(|q| {
                let v = world.robot.model_ee_pose(q).translation.vector;
                Vec3 {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                }
            })
            .collect();
    let msg = serde_json::json!({
        "timestamp": Time::from_secs(0.0), "joint_names": ctx.skill.joint_names, "t": p.t.iter().step_by(every).collect::<Vec<_>>(),
        "positions": p.y.iter().step_by(every).collect::<Vec<_>>(), "segment": p.segment.iter().step_by(every).collect::<Vec<_>>(),
        "segment_names": ctx.skill.segments.iter().map(|s| s.name.clone()).collect::<Vec<_>>(), "ee_path": ee,
    });
    m.write(topics::PLAN, 0.0, &msg)
}

pub(super) fn write_state(m: &mut McapRecorder, world: &World) -> Result<(), RecordError> {
    write_robot(m, world, world.time, &world.ee_pose(), true)
}

/// The robot at simulation time `t` with its tool at `ee`: joint states, tool pose, gripper and
/// every link's frame on `/tf` (and the part's, `with_part`). Teaching records the same.
pub(crate) fn write_robot(
    m: &mut McapRecorder,
    world: &World,
    t: f64,
    ee: &nalgebra::Isometry3<f64>,
    with_part: bool,
) -> Result<(), RecordError> {
    let js = world.joint_state();
    let joints = JointStateMsg {
        timestamp: Time::from_secs(t),
        name: js.names,
        position: js.position,
        velocity: js.velocity,
        effort: js.effort,
    };
    let (n_arm, gripper) = (world.robot.arm_dofs(), world.robot.gripper_command());
    m.write_robot_state(t, joints, n_arm, gripper.as_str(), ee)?;
    let links = world.link_poses();
    let part = world.part_pose().filter(|_| with_part);
    let frames = links.iter().map(|(name, pose)| (name.as_str(), pose));
    m.write_frames(t, frames.chain(part.as_ref().map(|p| ("part", p))))
}

/// One trial in the run's rerun recording: the animated robot and part, the camera image with
/// the true (green) and estimated (orange) model points, the planned and executed tool paths,
/// the outcome, and the summary plots.
pub(super) fn log_trial_rrd(
    r: &RrdRecorder,
    result: &TrialResult,
    trace: &Trace,
    offset: f64,
) -> Result<(), RecordError> {
    let rec = r.rec();
    rec.set_time_sequence("trial", result.index as i64);
    for (t, links, part) in &trace.frames {
        rec.set_duration_secs("run_time", offset + t);
        r.log_link_poses(links)?;
        if let Some(p) = part {
            rec.log("world/part", &crate::record::rerun_transform(p))
                .map_err(|e| r.err(e))?;
        }
    }
    rec.set_duration_secs("run_time", offset);
    log_camera(r, trace)?;
    let passed = result.outcome == Outcome::Pass;
    let (green, red) = (
        rerun::Color::from_rgb(40, 200, 60),
        rerun::Color::from_rgb(230, 50, 50),
    );
    // One entity per path, logged at each trial's time: a view shows the current trial's.
    for (path, points, colour) in [
        (
            "planned",
            &trace.planned_path,
            rerun::Color::from_rgb(80, 140, 255),
        ),
        ("executed", &trace.ee_path, if passed { green } else { red }),
    ] {
        let path = format!("world/paths/{path}");
        if points.is_empty() {
            rec.log(path, &rerun::Clear::flat()).map_err(|e| r.err(e))?;
        } else {
            let strip = rerun::LineStrips3D::new([points.clone()]).with_colors([colour]);
            rec.log(path, &strip).map_err(|e| r.err(e))?;
        }
    }
    // The estimated pose as axes beside the part's own (none when nothing was found).
    let estimate = "world/part_estimate";
    match &trace.est_pose {
        Some(p) => rec
            .log(estimate, &crate::record::rerun_transform(p))
            .and_then(|()| rec.log(estimate, &rerun::TransformAxes3D::new(0.04))),
        None => rec.log(estimate, &rerun::Clear::flat()),
    }
    .map_err(|e| r.err(e))?;
    let text = format!(
        "trial {}: {}{}{}",
        result.index,
        result.outcome,
        result
            .failure
            .map(|f| format!(" ({})", f.as_str()))
            .unwrap_or_default(),
        result
            .message
            .as_ref()
            .map(|m| format!(": {m}"))
            .unwrap_or_default()
    );
    let level = match passed {
        true => rerun::TextLogLevel::INFO,
        false => rerun::TextLogLevel::WARN,
    };
    rec.log("outcomes", &rerun::TextLog::new(text).with_level(level))
        .map_err(|e| r.err(e))?;
    log_trial_scalars(r, result)
}

/// The trial's figures on the `trial` timeline, each in the plot of its kind: grasped (beside
/// the success rate), the pose error (beside its limit), the cycle time (beside the mean).
fn log_trial_scalars(r: &RrdRecorder, result: &TrialResult) -> Result<(), RecordError> {
    let rec = r.rec();
    let grasped = if result.grasp_success { 1.0 } else { 0.0 };
    rec.log(series::GRASPED, &rerun::Scalars::single(grasped))
        .map_err(|e| r.err(e))?;
    rec.log(
        series::CYCLE_TIME,
        &rerun::Scalars::single(result.cycle_time_s),
    )
    .map_err(|e| r.err(e))?;
    if let Some(pe) = &result.pose_error {
        rec.log(
            series::POSE_ERROR,
            &rerun::Scalars::single(pe.translation_m * 1e3),
        )
        .map_err(|e| r.err(e))?;
    }
    Ok(())
}

/// The per-trial series of `run.rrd`, by plot: `summary/success`, `summary/pose_error` and
/// `summary/cycle_time`, each with the line it is judged against.
pub mod series {
    /// 1 when the trial grasped the part, 0 when not.
    pub const GRASPED: &str = "summary/success/grasped";
    /// The success rate of the trials so far.
    pub const SUCCESS_RATE: &str = "summary/success/rate";
    /// The gate's minimum success rate.
    pub const GATE_SUCCESS_RATE: &str = "summary/success/gate_minimum";
    /// The estimated pose's position error (mm).
    pub const POSE_ERROR: &str = "summary/pose_error/position_mm";
    /// 10 % of the part's diameter (mm): the ADD(-S) criterion of `simrig eval`.
    pub const POSE_ERROR_LIMIT: &str = "summary/pose_error/limit_mm";
    /// The trial's cycle time (s).
    pub const CYCLE_TIME: &str = "summary/cycle_time/seconds";
    /// The mean cycle time of the trials so far (s).
    pub const MEAN_CYCLE_TIME: &str = "summary/cycle_time/mean";
    /// The gate's maximum mean cycle time (s).
    pub const GATE_CYCLE_TIME: &str = "summary/cycle_time/gate_maximum_mean";

    /// Each series' name and colour, and whether it is drawn as points (one value per trial)
    /// rather than a line.
    #[rustfmt::skip]
    pub const STYLES: [(&str, &str, [u8; 3], bool); 8] = [
        (GRASPED,           "grasped (1) or not (0)",      [120, 120, 120], true),
        (SUCCESS_RATE,      "success rate so far",         [40, 200, 60],   false),
        (GATE_SUCCESS_RATE, "gate: minimum",               [230, 50, 50],   false),
        (POSE_ERROR,        "position error (mm)",         [255, 140, 0],   true),
        (POSE_ERROR_LIMIT,  "10 % of the part's diameter", [230, 50, 50],   false),
        (CYCLE_TIME,        "cycle time (s)",              [80, 140, 255],  true),
        (MEAN_CYCLE_TIME,   "mean so far (s)",             [40, 200, 60],   false),
        (GATE_CYCLE_TIME,   "gate: maximum mean (s)",      [230, 50, 50],   false),
    ];
}

/// Names and colours of the per-trial series (static, logged once when `run.rrd` opens).
pub fn log_series_styles(r: &RrdRecorder) -> Result<(), RecordError> {
    for (path, name, [red, green, blue], as_points) in series::STYLES {
        let colour = rerun::Color::from_rgb(red, green, blue);
        let logged = match as_points {
            true => r.rec().log_static(
                path,
                &rerun::SeriesPoints::new()
                    .with_names([name])
                    .with_colors([colour])
                    .with_marker_sizes([3.0]),
            ),
            false => r.rec().log_static(
                path,
                &rerun::SeriesLines::new()
                    .with_names([name])
                    .with_colors([colour]),
            ),
        };
        logged.map_err(|e| r.err(e))?;
    }
    Ok(())
}

/// The camera image with the true and estimated model points projected on it, under the
/// cell camera's pinhole.
fn log_camera(r: &RrdRecorder, trace: &Trace) -> Result<(), RecordError> {
    let Some((w, h, rgb)) = &trace.image else {
        return Ok(());
    };
    let rec = r.rec();
    let base = crate::record::CAMERA;
    rec.log(
        format!("{base}/image"),
        &rerun::Image::from_rgb24(rgb.clone(), [*w, *h]),
    )
    .map_err(|e| r.err(e))?;
    rec.log(
        format!("{base}/image/true"),
        &rerun::Points2D::new(trace.true_px.clone())
            .with_colors([rerun::Color::from_rgb(40, 200, 60)])
            .with_radii([1.5]),
    )
    .map_err(|e| r.err(e))?;
    let estimated = format!("{base}/image/estimated");
    match trace.est_px.is_empty() {
        // No estimate this trial: the previous trial's points must not show.
        true => rec.log(estimated, &rerun::Clear::flat()),
        false => rec.log(
            estimated,
            &rerun::Points2D::new(trace.est_px.clone())
                .with_colors([rerun::Color::from_rgb(255, 140, 0)])
                .with_radii([1.5]),
        ),
    }
    .map_err(|e| r.err(e))
}
