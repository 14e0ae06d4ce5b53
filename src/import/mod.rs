//! Demonstrations recorded on a robot: a rosbag2 bag of `sensor_msgs/msg/JointState` read as
//! simrig's own demonstration — joints renamed to the URDF's, resampled at the scenario's
//! teaching rate, and cut into the task's sub-tasks by markers or, without them, at the gripper's
//! events and the tool's pauses ([`segment`]).

pub mod segment;
pub mod series;

use crate::record::{BagDemo, Demo, DemoError, DemoSample, SubtaskSpan, read_bag};
use crate::scenario::{GripperAction, Scenario};
use crate::world::World;
use segment::{GripperEvent, Pause};
use std::collections::BTreeMap;
use std::path::Path;

/// How an imported demonstration was read and cut, for the user to check.
#[derive(Debug, Clone)]
pub struct ImportReport {
    /// Joint-state messages read.
    pub messages: usize,
    /// MCAP files read.
    pub files: usize,
    /// Joints used, URDF names.
    pub joints: Vec<String>,
    /// Length after resampling (s) and samples.
    pub duration: f64,
    /// Samples at the teaching rate.
    pub samples: usize,
    /// Out-of-order messages sorted and duplicated stamps dropped (most per joint).
    pub out_of_order: usize,
    /// See `out_of_order`.
    pub duplicates: usize,
    /// Longest interval between a joint's samples (s), and the joint.
    pub largest_gap: (f64, String),
    /// `markers` (the bag's sub-task markers) or `gripper and pauses`.
    pub segmented_by: &'static str,
    /// The gripper events found: (start s, `close` / `open`).
    pub gripper_events: Vec<(f64, String)>,
    /// Pauses of the tool found.
    pub pauses: usize,
}

/// A bag read as a demonstration of the scenario's task.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The demonstration (times from 0; `path` and `hash` are the bag's).
    pub demo: Demo,
    /// How it was read.
    pub report: ImportReport,
}

/// Reads the bag at `path` as a demonstration of the scenario's task by the robot of `world`.
pub fn import_bag(scenario: &Scenario, world: &World, path: &Path) -> Result<Imported, DemoError> {
    let cfg = &scenario.file.teaching.import;
    let bag = read_bag(path, &cfg.topic, cfg.marker_topic.as_deref())?;
    let invalid = |message: String| DemoError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let arm = world.robot.arm_joint_names();
    let fingers = world.robot.gripper_joint_names();
    let rate = scenario.file.teaching.record_rate_hz.get();
    let s = series::resample(
        &bag.joint_states,
        &cfg.joint_map,
        &arm,
        &fingers,
        rate,
        cfg.max_gap.get(),
    )
    .map_err(invalid)?;
    if s.t.len() < crate::record::MIN_DEMO_SAMPLES {
        return Err(invalid(format!(
            "{:.3} s of joint states in common to all joints: expected at least {} samples at {rate} Hz",
            s.t.last().copied().unwrap_or(0.0),
            crate::record::MIN_DEMO_SAMPLES
        )));
    }
    let events = segment::gripper_events(&s.t, &closedness(world, &s));
    let pauses = tool_pauses(scenario, world, &s);
    let actions: Vec<Option<GripperAction>> = (scenario.file.teaching.waypoints.iter())
        .map(|w| w.gripper)
        .collect();
    let last = s.t.last().copied().unwrap_or(0.0);
    let from_markers = marker_spans(scenario, &bag, s.t0_ns, last).map_err(invalid)?;
    let segmented_by = if from_markers.is_some() {
        "markers"
    } else {
        "gripper and pauses"
    };
    let spans = match from_markers {
        Some(spans) => spans,
        None => segment::segment(0.0, last, &actions, &events, &pauses).map_err(invalid)?,
    };
    let gripper_events: Vec<(f64, String)> = events.iter().map(event_name).collect();
    let report = ImportReport {
        messages: bag.joint_states.len(),
        files: bag.files.len(),
        joints: s.names.clone(),
        duration: s.t.last().copied().unwrap_or(0.0),
        samples: s.t.len(),
        out_of_order: s.out_of_order,
        duplicates: s.duplicates,
        largest_gap: s.largest_gap.clone(),
        segmented_by,
        gripper_events: gripper_events.clone(),
        pauses: pauses.len(),
    };
    let subtasks = (scenario.file.teaching.waypoints.iter().zip(&spans))
        .map(|(w, &(start, end))| SubtaskSpan {
            name: w.subtask.clone(),
            start,
            end,
        })
        .collect();
    let demo = Demo {
        path: path.to_path_buf(),
        hash: bag.hash.clone(),
        joint_names: s.names.clone(),
        samples: (s.t.iter().zip(s.q))
            .map(|(&t, q)| DemoSample { t, q })
            .collect(),
        subtasks,
        gripper_events,
        metadata: BTreeMap::new(),
    };
    Ok(Imported { demo, report })
}

fn event_name(e: &GripperEvent) -> (f64, String) {
    let name = match e.action {
        GripperAction::Close => "close",
        GripperAction::Open => "open",
    };
    (e.start, name.to_string())
}

/// How far closed the gripper is at each sample, 0 open to 1 closed: the mean over the listed
/// finger joints the bag has (0 throughout without any). The mean of both fingers, not the
/// driven one alone: a part held off-centre slides the pair sideways (the Panda's mimic
/// finger follows with slack), which moves each finger but not the opening.
fn closedness(world: &World, s: &series::Series) -> Vec<f64> {
    let strokes: Vec<(usize, f64, f64)> = (world.robot.finger_strokes().into_iter())
        .filter_map(|(name, open, closed)| {
            let col = s.names.iter().position(|n| *n == name)?;
            (closed != open).then_some((col, open, closed))
        })
        .collect();
    (s.q.iter())
        .map(|q| {
            let sum: f64 = (strokes.iter())
                .map(|&(c, o, z)| (q[c] - o) / (z - o))
                .sum();
            sum / strokes.len().max(1) as f64
        })
        .collect()
}

/// The tool's pauses: its speed from the arm's forward kinematics.
fn tool_pauses(scenario: &Scenario, world: &World, s: &series::Series) -> Vec<Pause> {
    let n_arm = world.robot.arm_dofs();
    let p: Vec<[f64; 3]> = (s.q.iter())
        .map(|q| {
            world
                .robot
                .model_ee_pose(&q[..n_arm])
                .translation
                .vector
                .into()
        })
        .collect();
    let axes: Vec<Vec<f64>> = (0..3)
        .map(|a| segment::rates(&s.t, &p.iter().map(|x| x[a]).collect::<Vec<_>>()))
        .collect();
    let speed: Vec<f64> = (0..s.t.len())
        .map(|k| (axes[0][k].powi(2) + axes[1][k].powi(2) + axes[2][k].powi(2)).sqrt())
        .collect();
    let cfg = &scenario.file.teaching.import;
    segment::pauses(&s.t, &speed, cfg.pause_speed.get(), cfg.pause_time.get())
}

/// The sub-task spans from the bag's markers, when the scenario names a marker topic and the
/// bag has messages on it: each names the sub-task that starts, or is `end`; they must name
/// the task's sub-tasks in order.
fn marker_spans(
    scenario: &Scenario,
    bag: &BagDemo,
    t0_ns: i64,
    t_last: f64,
) -> Result<Option<Vec<(f64, f64)>>, String> {
    let Some(topic) = &scenario.file.teaching.import.marker_topic else {
        return Ok(None);
    };
    if bag.markers.is_empty() {
        tracing::warn!(
            "{}: no sub-task markers on {topic}: cutting at the gripper's events and the tool's pauses",
            bag.path.display()
        );
        return Ok(None);
    }
    let want: Vec<&str> = (scenario.file.teaching.waypoints.iter())
        .map(|w| w.subtask.as_str())
        .collect();
    let mut spans: Vec<(String, f64, Option<f64>)> = Vec::new();
    for (ns, text) in &bag.markers {
        let t = (ns - t0_ns) as f64 * 1e-9;
        if let Some(open) = spans.last_mut().filter(|s| s.2.is_none()) {
            open.2 = Some(t);
        }
        if text.trim() != "end" {
            spans.push((text.trim().to_string(), t, None));
        }
    }
    let names: Vec<&str> = spans.iter().map(|s| s.0.as_str()).collect();
    if names != want {
        return Err(format!(
            "the markers on {topic} name the sub-tasks {names:?}; the task's are {want:?} (teaching.waypoints' subtask, in order)"
        ));
    }
    Ok(Some(
        (spans.into_iter())
            .map(|(_, a, b)| (a.clamp(0.0, t_last), b.unwrap_or(t_last).clamp(0.0, t_last)))
            .collect(),
    ))
}
