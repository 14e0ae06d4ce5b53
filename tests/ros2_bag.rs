//! `simrig bag`: a recording as a rosbag2 bag, read back by an independent reader (the PyPI
//! `rosbags` library, `tests/refs/rosbag2_read.py`): every message decodes with the ROS 2
//! message definitions, stamps are monotone, the joint states and transforms are simrig's own,
//! and bad input is one line that leaves nothing behind.

mod common;

use common::simrig;
use simrig::record::{FrameTransforms, read_demo};
use std::path::Path;

/// `simrig --recordings REC --no-rrd COMMAND scenarios/brass_bushing.yaml EXTRA…`.
fn on_default(rec: &Path, command: &str, extra: &[&str]) -> (i32, String, String) {
    let scenario = common::root().join("scenarios/brass_bushing.yaml");
    common::simrig_on(rec, command, &scenario, extra)
}

/// A JSON array of numbers.
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// A JSON array of strings.
fn strs(v: &serde_json::Value) -> Vec<&str> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect()
}

/// `simrig bag RECORDING --out BAG`.
fn bag_to(recording: &Path, bag: &Path) -> (i32, String, String) {
    simrig(&[
        "bag",
        recording.to_str().unwrap(),
        "--out",
        bag.to_str().unwrap(),
    ])
}

#[test]
fn a_demonstration_exported_as_a_bag_reads_back_with_an_independent_reader() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let scenario = common::root().join("scenarios/brass_bushing.yaml");
    let (code, _, err) = on_default(&rec, "teach", &["--ros2"]);
    assert_eq!(code, 0, "{err}");
    let demo = rec.join("brass_bushing/demo.mcap");
    let bag = rec.join("brass_bushing/demo_ros2");
    assert!(bag.join("metadata.yaml").is_file() && bag.join("demo_ros2_0.mcap").is_file());
    // `simrig bag` writes the same messages from the recording, into a bag of its own name.
    let again = dir.path().join("again");
    let (code, stdout, err) = bag_to(&demo, &again);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("sensor_msgs/msg/JointState") && stdout.contains("/gripper"),
        "{stdout}"
    );
    let meta = |b: &std::path::Path, f: &str| {
        std::fs::read_to_string(b.join("metadata.yaml"))
            .unwrap()
            .replace(f, "FILE")
    };
    assert_eq!(meta(&bag, "demo_ros2_0.mcap"), meta(&again, "again_0.mcap"));
    let r = common::run_reference("rosbag2_read.py", &[&bag]);
    // Every channel with a ROS 2 type, every message decoded, stamps monotone.
    let types = [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/ee_pose", "geometry_msgs/msg/PoseStamped"),
        ("/human/wrench", "geometry_msgs/msg/WrenchStamped"),
        ("/subtask", "std_msgs/msg/String"),
    ];
    let mut total = 0;
    for (topic, ty) in types {
        let t = &r["topics"][topic];
        assert_eq!(t["type"], ty, "{topic}: {t}");
        assert_eq!(t["monotone"], true, "{topic}");
        total += t["count"].as_u64().unwrap();
    }
    assert_eq!(r["message_count"].as_u64(), Some(total));
    // The joint states are the demonstration simrig fits from, sample for sample.
    let own = read_demo(&demo).expect("demo");
    let states = r["joint_states"].as_array().unwrap();
    assert_eq!(states.len(), own.samples.len());
    for (s, o) in states.iter().zip(&own.samples) {
        let names: Vec<&str> = strs(&s["name"]);
        assert_eq!(&names[..own.joint_names.len()], own.joint_names.as_slice());
        let q: Vec<f64> = floats(&s["position"]);
        assert!(q.iter().zip(&o.q).all(|(a, b)| a == b), "{q:?} {:?}", o.q);
        assert_eq!(s["t"].as_u64(), Some((o.t * 1e9).round() as u64));
    }
    // The first /tf is the recording's own, frame for frame.
    let bytes = std::fs::read(&demo).unwrap();
    let first: FrameTransforms = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == "/tf")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .unwrap();
    let tf = r["first_tf"].as_array().unwrap();
    assert_eq!(tf.len(), first.transforms.len());
    for (a, b) in tf.iter().zip(&first.transforms) {
        assert_eq!(a["parent"], b.parent_frame_id.as_str());
        assert_eq!(a["child"], b.child_frame_id.as_str());
        let t: Vec<f64> = floats(&a["translation"]);
        assert_eq!(t, [b.translation.x, b.translation.y, b.translation.z]);
    }
    // And it is the robot's forward kinematics at the first joint state (every link but the
    // camera, within 0.1 mm of the model's pose of it).
    let world =
        simrig::world::World::from_scenario(&simrig::scenario::Scenario::load(&scenario).unwrap())
            .unwrap();
    let model = &world.robot.model;
    let mut q = vec![0.0; model.joints.len()];
    let s0 = &states[0];
    for (n, v) in strs(&s0["name"]).into_iter().zip(floats(&s0["position"])) {
        q[model.joint_index(n).expect("a joint of the URDF")] = v;
    }
    model.apply_mimics(&mut q);
    let fk = model.forward_kinematics(&q);
    let mut links = 0;
    for a in tf {
        let Some(li) = model.link_index(a["child"].as_str().unwrap()) else {
            continue;
        };
        let p = (world.robot.world_from_base * fk[li]).translation.vector;
        let t: Vec<f64> = floats(&a["translation"]);
        assert!(
            (p - nalgebra::Vector3::new(t[0], t[1], t[2])).norm() < 1e-4,
            "{a}: FK {p:?}"
        );
        links += 1;
    }
    assert!(links >= 6, "{links} links in the first /tf");
    let markers: Vec<&str> = strs(&r["subtask"]);
    assert_eq!(markers.first(), Some(&"begin approach"), "{markers:?}");
    assert_eq!(markers.len(), 2 * own.subtasks.len());
    // Exporting onto an existing bag, or a file that is not an MCAP: one line, nothing written.
    let (code, _, err) = simrig(&["bag", demo.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.trim().lines().count() == 1 && err.contains("already exists"),
        "{err}"
    );
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap").unwrap();
    let out = dir.path().join("junk_bag");
    let (code, _, err) = bag_to(&junk, &out);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.trim().lines().count() == 1 && err.contains("junk.mcap"),
        "{err}"
    );
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn run_ros2_writes_a_bag_beside_each_trial_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let out = dir.path().join("run");
    let scenario = common::root().join("scenarios/brass_bushing.yaml");
    let out_s = out.to_str().unwrap();
    let (code, stdout, err) = on_default(
        &rec,
        "run",
        &[
            "--perception",
            "oracle",
            "--trials",
            "2",
            "--ros2",
            "--out",
            out_s,
        ],
    );
    assert_eq!(code, 0, "{stdout}\n{err}");
    for k in 0..2 {
        let bag = out.join(format!("trial_{k}_ros2"));
        let r = common::run_reference("rosbag2_read.py", &[&bag]);
        for (topic, ty) in [
            ("/camera/image", "sensor_msgs/msg/CompressedImage"),
            ("/camera/calibration", "sensor_msgs/msg/CameraInfo"),
            ("/part/estimated_pose", "geometry_msgs/msg/PoseStamped"),
            ("/joint_states", "sensor_msgs/msg/JointState"),
        ] {
            assert_eq!(r["topics"][topic]["type"], ty, "{k} {topic}: {r}");
            assert_eq!(r["topics"][topic]["monotone"], true);
        }
        // The image is the trial's JPEG, byte for byte the start of one.
        assert_eq!(r["image_magic"].as_str().map(|m| &m[..4]), Some("ffd8"));
    }
    // --ros2 needs the trial recordings it converts.
    let (code, _, err) = simrig(&["run", scenario.to_str().unwrap(), "--ros2", "--no-mcap"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--no-mcap") && err.trim().lines().count() == 1,
        "{err}"
    );
}
