//! Kinesthetic teaching: the scripted human reaches every waypoint, demo.mcap reads back with
//! the mcap crate, joint states replay to the recorded poses, and runs are deterministic.

mod common;

use simrig::assets::RobotModel;
use simrig::record::{FrameTransforms, JointStateMsg, PoseInFrame, read_demo, topics};
use simrig::stages::{TeachOptions, teach};
use std::collections::{BTreeMap, BTreeSet};

fn teach_into(dir: &std::path::Path) -> anyhow::Result<simrig::stages::TeachOutcome> {
    let opts = TeachOptions {
        recordings_root: dir.to_path_buf(),
        write_rrd: true,
        progress: false,
        interrupt: None,
    };
    Ok(teach(&common::default_scenario(), &opts)?)
}

/// Per topic: (log time in ns, payload) of each message.
type ByTopic = BTreeMap<String, Vec<(u64, Vec<u8>)>>;

fn messages(path: &std::path::Path) -> anyhow::Result<ByTopic> {
    let bytes = std::fs::read(path)?;
    let mut out = ByTopic::new();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    Ok(out)
}

#[test]
fn demonstration_reaches_every_waypoint_and_records_every_channel() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let out = teach_into(dir.path())?;
    let scenario = common::default_scenario();
    assert_eq!(
        out.arrival_errors.len(),
        scenario.file.teaching.waypoints.len()
    );
    for (i, e) in out.arrival_errors.iter().enumerate() {
        assert!(
            *e < 0.01,
            "waypoint {i} reached only within {:.1} mm",
            e * 1e3
        );
    }
    assert!(out.peak_force <= scenario.file.teaching.hand.max_force.get() + 1e-9);
    // The taught task really moved the part: lifted, carried, put down near the place target.
    assert!(
        out.part_peak_lift > 0.05,
        "the part was lifted {:.1} mm",
        out.part_peak_lift * 1e3
    );
    let end = out.part_final.expect("part").translation.vector;
    let target = scenario.file.cell.place_target.xy;
    assert!(
        ((end.x - target[0]).powi(2) + (end.y - target[1]).powi(2)).sqrt() < 0.02,
        "part ends at {end:?}"
    );

    let msgs = messages(&out.demo)?;
    for topic in topics::DEMO {
        assert!(
            msgs.get(topic).is_some_and(|v| !v.is_empty()),
            "channel {topic} missing or empty"
        );
    }
    for (topic, list) in &msgs {
        assert!(
            list.windows(2).all(|w| w[1].0 >= w[0].0),
            "{topic}: timestamps go back"
        );
    }
    let js = &msgs[topics::JOINT_STATES];
    assert!(
        js.windows(2).all(|w| w[1].0 > w[0].0),
        "joint-state stamps must be strictly increasing"
    );
    let markers: Vec<String> = msgs[topics::SUBTASK]
        .iter()
        .map(|(_, d)| String::from_utf8_lossy(d).into_owned())
        .collect();
    assert_eq!(
        markers.len(),
        12,
        "six sub-tasks, each begin and end: {markers:?}"
    );

    // The demonstration reads back through simrig's own reader with the sub-tasks in order.
    let demo = read_demo(&out.demo)?;
    let names: Vec<&str> = demo.subtasks.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        ["approach", "grasp", "lift", "transfer", "place", "retreat"]
    );
    assert_eq!(demo.metadata["simrig"]["scenario_hash"], scenario.hash);
    assert!(out.rrd.as_ref().is_some_and(|p| p.exists()));
    Ok(())
}

#[test]
fn recorded_joint_states_replay_to_the_recorded_poses() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let out = teach_into(dir.path())?;
    let scenario = common::default_scenario();
    let model = RobotModel::load(&scenario.resolve(&scenario.file.robot.urdf))?;
    let tcp = model.link_index("tcp").expect("tcp");
    let msgs = messages(&out.demo)?;
    let poses: BTreeMap<u64, PoseInFrame> = msgs[topics::EE_POSE]
        .iter()
        .map(|(t, d)| Ok((*t, serde_json::from_slice(d)?)))
        .collect::<anyhow::Result<_>>()?;
    let tfs: BTreeMap<u64, FrameTransforms> = msgs[topics::TF]
        .iter()
        .map(|(t, d)| Ok((*t, serde_json::from_slice(d)?)))
        .collect::<anyhow::Result<_>>()?;
    let mut checked = 0;
    for (t, data) in msgs[topics::JOINT_STATES].iter().step_by(10) {
        let js: JointStateMsg = serde_json::from_slice(data)?;
        let mut q = vec![0.0; model.joints.len()];
        for (n, v) in js.name.iter().zip(&js.position) {
            q[model
                .joint_index(n)
                .expect("recorded joint exists in the URDF")] = *v;
        }
        let fk = model.forward_kinematics(&q);
        let recorded = poses[t].pose.to_iso();
        let err = (fk[tcp].translation.vector - recorded.translation.vector).norm();
        assert!(
            err < 1e-5,
            "t = {t} ns: FK of the joint states is {err} m from the recorded tool pose"
        );
        // Every link's tf agrees with FK too.
        let links: BTreeSet<&str> = tfs[t]
            .transforms
            .iter()
            .map(|f| f.child_frame_id.as_str())
            .collect();
        assert!(links.contains("flange_link") && links.contains("finger_left"));
        for f in &tfs[t].transforms {
            let li = model
                .link_index(&f.child_frame_id)
                .expect("tf names a URDF link");
            let p = nalgebra::Vector3::new(f.translation.x, f.translation.y, f.translation.z);
            assert!(
                (p - fk[li].translation.vector).norm() < 1e-5,
                "{}",
                f.child_frame_id
            );
        }
        checked += 1;
    }
    assert!(checked > 50);
    Ok(())
}

#[test]
fn two_teach_runs_give_byte_identical_joint_states() -> anyhow::Result<()> {
    let (a, b) = (tempfile::tempdir()?, tempfile::tempdir()?);
    let ma = messages(&teach_into(a.path())?.demo)?;
    let mb = messages(&teach_into(b.path())?.demo)?;
    assert_eq!(ma[topics::JOINT_STATES], mb[topics::JOINT_STATES]);
    assert_eq!(ma[topics::HUMAN_WRENCH], mb[topics::HUMAN_WRENCH]);
    Ok(())
}

#[test]
fn fit_learns_the_taught_skill_from_demo_mcap() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    teach_into(dir.path())?;
    let scenario = common::default_scenario();
    let out = simrig::stages::fit(
        &scenario,
        &simrig::stages::FitOptions {
            recordings_root: dir.path().to_path_buf(),
            write_rrd: true,
        },
    )?;
    let file: simrig::stages::SkillFile = serde_json::from_slice(&std::fs::read(&out.skill_path)?)?;
    let names: Vec<&str> = file
        .skill
        .segments
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["approach", "grasp", "lift", "transfer", "place", "retreat"]
    );
    assert_eq!(
        file.skill.joint_names.len(),
        6,
        "arm joints only, fingers excluded"
    );
    assert_eq!(
        file.gripper_after,
        ["open", "close", "close", "close", "open", "open"]
    );
    let demo = read_demo(&dir.path().join("brass_bushing/demo.mcap"))?;
    assert_eq!(file.demo_hash, demo.hash);
    for (j, rms) in file.reproduction_rms.iter().enumerate() {
        // 1.5 % of the range, or 1 mrad for joints that barely move.
        assert!(
            *rms < (0.015 * out.joint_ranges[j]).max(1e-3),
            "joint {j}: RMS {rms} for range {}",
            out.joint_ranges[j]
        );
    }
    assert!(out.rrd.as_ref().is_some_and(|p| p.exists()));
    // Replanning the skill with the demonstrated goals ends where the demonstration ended.
    let plan = file.skill.plan(
        &demo.samples[0].q[..6],
        &[0.0; 6],
        &file.skill.demo_goals(),
        1.0,
        0.01,
        1e-4,
    )?;
    let last = demo.samples.last().expect("samples");
    for j in 0..6 {
        assert!((plan.y.last().expect("plan")[j] - last.q[j]).abs() < 5e-3);
    }
    Ok(())
}

#[test]
fn ctrl_c_and_sigterm_stop_teaching_and_keep_no_partial_recording() -> anyhow::Result<()> {
    // A demonstration that dwells for a minute, interrupted after half a second.
    let text = common::default_text_with(
        "gripper: close, dwell: 0.5}",
        "gripper: close, dwell: 60.0}",
    );
    let dir = tempfile::tempdir()?;
    let text = text.replace("../sim/", &format!("{}/sim/", common::root().display()));
    let scenario = dir.path().join("long.yaml");
    std::fs::write(&scenario, text)?;
    for signal in ["-INT", "-TERM"] {
        let rec = dir.path().join(format!("recordings{signal}"));
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_simrig"))
            .args([
                "teach",
                &scenario.to_string_lossy(),
                "--recordings",
                &rec.to_string_lossy(),
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()?;
        // Signal once teaching is under way: the stage has taken the scenario's lock (the
        // process start alone, loading libtorch, can take most of a second on a slow host).
        let started = std::time::Instant::now();
        let locked = || {
            std::fs::read_dir(rec.join("brass_bushing")).is_ok_and(|d| {
                d.flatten()
                    .any(|e| e.file_name().to_string_lossy().ends_with(".lock"))
            })
        };
        while !locked() && started.elapsed().as_secs() < 120 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()?;
        let out = child.wait_with_output()?;
        assert_eq!(
            out.status.code(),
            Some(130),
            "{signal}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // Only the (empty) advisory lock file stays.
        let left: Vec<_> = std::fs::read_dir(rec.join("brass_bushing"))?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| !n.ends_with(".lock"))
            .collect();
        assert!(left.is_empty(), "{signal}: partial files left: {left:?}");
    }
    Ok(())
}
