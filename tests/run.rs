//! `simrig run` end to end with the oracle estimator (the learned net is exercised in
//! tests/pose.rs and measured in BENCHMARKS.md): the gate both ways, determinism and sharding,
//! recordings, faults, interruption.

mod common;

use mcap::MessageStream;
use simrig::report::{Report, plots, read_report};
use std::path::Path;
use std::process::Command;

use common::{scenario, simrig};

/// `simrig --recordings REC --no-rrd run SCENARIO --perception oracle --out OUT EXTRA…`: the
/// standard output of a run that ended with its gate (exit 0 or 1).
fn oracle_run(rec: &str, scenario: &Path, out: &Path, extra: &[&str]) -> String {
    let (s, o) = (scenario.to_string_lossy(), out.to_string_lossy());
    let mut args = vec![
        "--recordings",
        rec,
        "--no-rrd",
        "run",
        &s,
        "--perception",
        "oracle",
        "--out",
        &o,
    ];
    args.extend_from_slice(extra);
    let (code, stdout, err) = simrig(&args);
    assert!(code == 0 || code == 1, "stdout {stdout}\nstderr {err}");
    stdout
}

fn without_timing(mut r: Report) -> Report {
    r.timing = Default::default();
    r
}

#[test]
fn the_gate_passes_and_fails_and_junit_lists_the_failing_trials() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec");
    let rec_s = rec.to_string_lossy().to_string();
    let pass = scenario(
        tmp.path(),
        "pass",
        &[
            ("  grasp_success_rate: 0.9", "  grasp_success_rate: 0.5"),
            ("  success_rate: 0.85", "  success_rate: 0.5"),
        ],
    );
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec_s,
        "run",
        pass.to_str().unwrap_or_default(),
        "--trials",
        "3",
        "--perception",
        "oracle",
    ]);
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    assert!(out.contains("PASS"), "{out}");
    let dir = rec.join("brass_bushing/seed7-oracle");
    let report = read_report(&dir.join("report.json"))?;
    assert_eq!(report.trials.len(), 3);
    assert!(
        report.summary.grasps >= 2,
        "oracle grasps {}/3: {:?}",
        report.summary.grasps,
        report.trials.iter().map(|t| &t.message).collect::<Vec<_>>()
    );
    // Every trial recording reads back with the documented channels.
    for k in 0..3 {
        let bytes = std::fs::read(dir.join(format!("trial_{k}.mcap")))?;
        let mut topics = std::collections::BTreeSet::new();
        let mut count = 0;
        for m in MessageStream::new(&bytes)? {
            let m = m?;
            topics.insert(m.channel.topic.clone());
            count += 1;
            if m.channel.topic == "/camera/image" {
                let v: serde_json::Value = serde_json::from_slice(&m.data)?;
                assert_eq!(v["format"], "jpeg");
                assert!(
                    v["data"].as_str().is_some_and(|d| d.starts_with("/9j/")),
                    "base64 JPEG"
                );
            }
        }
        for t in simrig::record::topics::TRIAL {
            assert!(topics.contains(t), "trial_{k}.mcap lacks {t}: {topics:?}");
        }
        assert!(count > 100, "{count} messages");
    }
    assert!(dir.join("run.rrd").metadata()?.len() > 10_000);
    plots_agree_with_the_report(&dir, &report)?;
    // An impossible threshold: exit 1, and junit.xml names the gate as failed.
    let fail = scenario(
        tmp.path(),
        "fail",
        &[(
            "  grasp_success_rate: 0.9",
            "  grasp_success_rate: 1.0\n  confidence: 0.99",
        )],
    );
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec_s,
        "run",
        fail.to_str().unwrap_or_default(),
        "--trials",
        "3",
        "--perception",
        "oracle",
        "--no-mcap",
        "--out",
        &tmp.path().join("failrun").to_string_lossy(),
    ]);
    assert_eq!(code, 1, "stdout {out}\nstderr {err}");
    assert!(out.contains("FAIL"), "{out}");
    let junit = std::fs::read_to_string(tmp.path().join("failrun/junit.xml"))?;
    assert!(
        junit.contains("<testcase")
            && junit.contains("name=\"trial_2\"")
            && junit.contains("name=\"gate.grasp_success_rate\"")
            && junit.contains("<failure type=\"gate\""),
        "{junit}"
    );
    // Grasped but never placed: the grasp rate holds, the success rate does not, the gate fails.
    let unplaced = scenario(
        tmp.path(),
        "unplaced",
        &[(
            "  yaw_range: 3.141592653589793",
            "  yaw_range: 3.141592653589793\n  place_tolerance: {position: 0.000001, tilt: 0.26}",
        )],
    );
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec_s,
        "--no-rrd",
        "run",
        unplaced.to_str().unwrap_or_default(),
        "--trials",
        "3",
        "--perception",
        "oracle",
        "--no-mcap",
        "--out",
        &tmp.path().join("unplaced").to_string_lossy(),
    ]);
    assert_eq!(code, 1, "stdout {out}\nstderr {err}");
    let r = read_report(&tmp.path().join("unplaced/report.json"))?;
    assert_eq!(r.summary.successes, 0, "{:?}", r.summary);
    let g = r.gate.expect("gate");
    let by = |m: &str| g.criteria.iter().find(|c| c.metric == m).map(|c| c.passed);
    assert_eq!(by("grasp_success_rate"), Some(true), "{g:?}");
    assert_eq!(by("success_rate"), Some(false), "{g:?}");
    assert!(!g.passed);
    // Nothing placed: every marker of the outcome plot is a red cross, none a green dot.
    let png = tmp.path().join("unplaced").join(plots::OUTCOME_PNG);
    assert!(pixels_near(&png, plots::FAIL_RGB)? > 200);
    assert_eq!(pixels_near(&png, plots::PASS_RGB)?, 0);
    Ok(())
}

/// Pixels of a PNG within 40 per channel of `rgb`.
fn pixels_near(png: &Path, rgb: [u8; 3]) -> anyhow::Result<usize> {
    let img = image::open(png)?.to_rgb8();
    Ok(img
        .pixels()
        .filter(|p| (0..3).all(|k| p.0[k].abs_diff(rgb[k]) <= 40))
        .count())
}

/// The run's PNG plots are there; `run.rrd`, read back with the rerun SDK, holds the same
/// plots (one point per trial, coloured by its outcome; the cycle-time bars count every
/// trial) and passes `rerun rrd verify`.
fn plots_agree_with_the_report(dir: &Path, report: &Report) -> anyhow::Result<()> {
    for name in [
        plots::OUTCOME_PNG,
        plots::POSE_ERROR_PNG,
        plots::CYCLE_TIME_PNG,
    ] {
        let img = image::open(dir.join(name))?;
        assert!(img.width() >= 800 && img.height() >= 400, "{name}");
    }
    let rrd = dir.join("run.rrd");
    let tray = Path::new("/plots/outcome_over_tray");
    let (passed, failed) = (
        Path::new("/plots/cycle_time/passed"),
        Path::new("/plots/cycle_time/failed"),
    );
    let v = common::run_reference("rrd_contents.py", &[&rrd, tray, passed, failed]);
    let n = report.trials.len();
    let colours = &v["data"]["/plots/outcome_over_tray"]["Points2D:colors"][0];
    let colour = |c: [u8; 3]| u64::from_be_bytes([0, 0, 0, 0, c[0], c[1], c[2], 255]);
    for (t, c) in report
        .trials
        .iter()
        .zip(colours.as_array().expect("colours"))
    {
        let want = match t.outcome {
            simrig::trial::Outcome::Pass => colour(plots::PASS_RGB),
            simrig::trial::Outcome::Fail => colour(plots::FAIL_RGB),
        };
        assert_eq!(c.as_u64(), Some(want), "trial {}: {c}", t.index);
    }
    assert_eq!(colours.as_array().map(Vec::len), Some(n), "{v}");
    let bars = |e: &str| -> f64 {
        v["data"][e]["BarChart:values"][0][0]["buffer"]
            .as_array()
            .map(|b| b.iter().filter_map(|x| x.as_f64()).sum())
            .unwrap_or(0.0)
    };
    let counted = bars("/plots/cycle_time/passed") + bars("/plots/cycle_time/failed");
    assert_eq!(counted, n as f64, "{v}");
    assert_eq!(v["entities"]["/plots/outcome_over_tray"]["static"], true);
    common::rrd_verify(&rrd);
    Ok(())
}

#[test]
fn same_seed_same_report_for_any_job_count_and_shards_merge_into_the_whole_run()
-> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "det", &[]);
    let s = s.to_str().unwrap_or_default();
    let run = |extra: &[&str], out: &str| -> anyhow::Result<Report> {
        let out = tmp.path().join(out);
        let mut args = vec![
            "--recordings",
            &rec,
            "--no-rrd",
            "run",
            s,
            "--trials",
            "4",
            "--perception",
            "oracle",
            "--no-mcap",
            "--out",
        ];
        let o = out.to_string_lossy().to_string();
        args.push(&o);
        args.extend_from_slice(extra);
        let (code, stdout, err) = simrig(&args);
        assert!(code == 0 || code == 1, "stdout {stdout}\nstderr {err}");
        Ok(read_report(&out.join("report.json"))?)
    };
    let a = run(&["--jobs", "1"], "a")?;
    let b = run(&["--jobs", "1"], "b")?;
    assert_eq!(
        without_timing(a.clone()),
        without_timing(b),
        "two identical runs differ"
    );
    // Three workers taking trials as they come put the results back in index order: the
    // same report as one worker's.
    let c = run(&["--jobs", "3"], "c")?;
    assert_eq!(
        without_timing(c),
        without_timing(a.clone()),
        "--jobs 3 differs from --jobs 1"
    );
    let s0 = run(&["--shard", "0/2"], "s0")?;
    let s1 = run(&["--shard", "1/2"], "s1")?;
    assert_eq!(
        s1.trials.iter().map(|t| t.index).collect::<Vec<_>>(),
        vec![1, 3]
    );
    assert_eq!(
        s0.trials.iter().map(|t| t.index).collect::<Vec<_>>(),
        vec![0, 2]
    );
    assert_eq!(s0.shard.as_deref(), Some("0/2"));
    let (code, out, err) = simrig(&[
        "merge",
        &tmp.path().join("s0/report.json").to_string_lossy(),
        &tmp.path().join("s1/report.json").to_string_lossy(),
        "--out",
        &tmp.path().join("m").to_string_lossy(),
    ]);
    assert!(code == 0 || code == 1, "stdout {out}\nstderr {err}");
    let merged = read_report(&tmp.path().join("m/report.json"))?;
    assert_eq!(
        without_timing(merged),
        without_timing(a),
        "merged shards differ from the whole run"
    );
    // Shards of different runs do not merge.
    let other = run(&["--seed", "8", "--shard", "1/2"], "s8")?;
    assert_eq!(other.seed, 8);
    let (code, _, err) = simrig(&[
        "merge",
        &tmp.path().join("s0/report.json").to_string_lossy(),
        &tmp.path().join("s8/report.json").to_string_lossy(),
        "--out",
        &tmp.path().join("m2").to_string_lossy(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("s8/report.json") && err.contains("not shards of one run"),
        "{err}"
    );
    // An incomplete or repeated shard set is not the whole run.
    let s0 = tmp
        .path()
        .join("s0/report.json")
        .to_string_lossy()
        .to_string();
    for (args, mention) in [
        (vec!["merge", &*s0], "shard 1/2 is missing"),
        (vec!["merge", &*s0, &*s0], "given twice"),
    ] {
        let (code, _, err) = simrig(&args);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(mention), "{err}");
    }
    // A report from a future format, or with a trial outside its run, is refused.
    let text = std::fs::read_to_string(&s0)?;
    for (name, from, to, mention) in [
        (
            "future.json",
            "\"simrig-report-2\"",
            "\"simrig-report-9\"",
            "report format",
        ),
        (
            "far.json",
            "\"index\": 2,",
            "\"index\": 1000000000000000000,",
            "outside the run",
        ),
    ] {
        assert!(text.contains(from), "{from} not in the report");
        let p = tmp.path().join(name);
        std::fs::write(&p, text.replacen(from, to, 1))?;
        let s1 = tmp
            .path()
            .join("s1/report.json")
            .to_string_lossy()
            .to_string();
        let (code, _, err) = simrig(&["merge", &p.to_string_lossy(), &s1]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(mention) && err.contains(name), "{err}");
    }
    Ok(())
}

#[test]
fn an_unreachable_part_fails_that_trial_and_the_run_goes_on() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    // The teaching tray stays where the arm reaches it; the trials' part lies 1.6 m away.
    let s = scenario(
        tmp.path(),
        "far",
        &[
            (
                "  offset_range: [0.04, 0.04]",
                "  offset_range: [0.0, 0.0]\n  part_offset: [1.2, 0.0]",
            ),
            (
                "table: {size: [1.2, 1.0, 0.05]",
                "table: {size: [3.0, 1.0, 0.05]",
            ),
        ],
    );
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        s.to_str().unwrap_or_default(),
        "--trials",
        "2",
        "--perception",
        "oracle",
        "--out",
        &tmp.path().join("far").to_string_lossy(),
    ]);
    assert_eq!(code, 1, "stdout {out}\nstderr {err}");
    let r = read_report(&tmp.path().join("far/report.json"))?;
    assert_eq!(r.trials.len(), 2, "the run went on after the first failure");
    for t in &r.trials {
        assert_eq!(t.failure.map(|f| f.as_str()), Some("unreachable"), "{t:?}");
        assert!(
            t.message
                .as_deref()
                .is_some_and(|m| m.contains("no IK solution")),
            "{t:?}"
        );
        // Every failed trial says how to replay it, in the report, the table and JUnit.
        let replay = t.replay.as_deref().unwrap_or_default();
        assert!(
            replay.ends_with(&format!("--seed 7 --perception oracle --trial {}", t.index)),
            "{replay}"
        );
        assert!(out.contains(replay), "{out}");
    }
    let junit = std::fs::read_to_string(tmp.path().join("far/junit.xml"))?;
    assert!(junit.contains("replay: simrig run"), "{junit}");
    // The CI page's summary has the verdict, the failures by reason and their replays.
    let md = std::fs::read_to_string(tmp.path().join("far/summary.md"))?;
    assert!(
        md.contains("**FAIL**") && md.contains("Failures: unreachable 2"),
        "{md}"
    );
    assert!(md.contains("--trial 1`"), "{md}");
    Ok(())
}

#[test]
fn a_replayed_trial_is_the_same_trial_as_in_the_full_run() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "replay", &[]);
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["--trials", "3"];
        args.extend_from_slice(extra);
        oracle_run(&rec, &s, &tmp.path().join(out), &args);
    };
    run(&[], "full");
    run(&["--trial", "2"], "one");
    let full = read_report(&tmp.path().join("full/report.json"))?;
    let one = read_report(&tmp.path().join("one/report.json"))?;
    assert_eq!(one.trials, vec![full.trials[2].clone()]);
    let mcap = |dir: &str| std::fs::read(tmp.path().join(dir).join("trial_2.mcap"));
    assert!(mcap("one")? == mcap("full")?, "the replay's MCAP differs");
    assert!(!tmp.path().join("one/trial_0.mcap").exists());
    // A trial the run does not have is one clear line.
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "run",
        s.to_str().unwrap_or_default(),
        "--trials",
        "3",
        "--trial",
        "3",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--trial 3: the run has trials 0 to 2"),
        "{err}"
    );
    Ok(())
}

/// A 50-trial oracle run in the background (stderr captured).
fn start_long_run(rec: &str, scenario: &Path, out: &Path) -> std::io::Result<std::process::Child> {
    Command::new(env!("CARGO_BIN_EXE_simrig"))
        .args([
            "--recordings",
            rec,
            "run",
            scenario.to_str().unwrap_or_default(),
            "--trials",
            "50",
            "--perception",
            "oracle",
            "--out",
            &out.to_string_lossy(),
        ])
        .env("XDG_RUNTIME_DIR", "/tmp")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
}

/// Waits (at most 4 minutes) until `path` exists.
fn wait_for(path: &Path) {
    let t0 = std::time::Instant::now();
    while !path.exists() {
        assert!(
            t0.elapsed().as_secs() < 240,
            "no trial finished in 4 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// Waits (at most 4 minutes) until `n` trial MCAPs are complete in `dir`.
fn wait_for_trials(dir: &Path, n: usize) {
    let t0 = std::time::Instant::now();
    let count = || {
        std::fs::read_dir(dir).map_or(0, |d| {
            d.flatten()
                .filter(|e| {
                    let name = e.file_name().to_string_lossy().to_string();
                    name.starts_with("trial_") && name.ends_with(".mcap")
                })
                .count()
        })
    };
    while count() < n {
        assert!(
            t0.elapsed().as_secs() < 240,
            "{n} trials did not finish in 4 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

#[test]
fn interrupting_a_run_keeps_finished_trials_and_writes_no_report() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "int", &[]);
    let out = tmp.path().join("int");
    let mut child = start_long_run(&rec, &s, &out)?;
    // Two finished trials (on two workers, trial 1 may finish before trial 0).
    wait_for_trials(&out, 2);
    // SIGKILL: nothing can be cleaned up, yet finished files are complete.
    child.kill()?;
    child.wait()?;
    assert!(
        !out.join("report.json").exists() && !out.join("junit.xml").exists(),
        "a report after an interrupted run"
    );
    let mut finished = 0;
    for e in std::fs::read_dir(&out)? {
        let name = e?.file_name().to_string_lossy().to_string();
        if name.starts_with("trial_") && name.ends_with(".mcap") {
            let bytes = std::fs::read(out.join(&name))?;
            let n = MessageStream::new(&bytes)?.count();
            assert!(n > 10, "{name} has {n} messages");
            finished += 1;
        }
    }
    assert!(finished >= 2, "{finished} finished trials");

    // Ctrl-C (SIGINT): the current trial finishes, the rerun file is closed, exit 130.
    let out2 = tmp.path().join("int2");
    let child = start_long_run(&rec, &s, &out2)?;
    wait_for(&out2.join("trial_0.mcap"));
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()?;
    let done = child.wait_with_output()?;
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted after") && err.contains("no report"),
        "{err}"
    );
    assert!(!out2.join("report.json").exists());
    assert!(
        out2.join("run.rrd").exists(),
        "the rerun recording is closed on Ctrl-C"
    );
    Ok(())
}

#[test]
fn bad_run_input_is_one_clear_line() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    // No trials section.
    let text = std::fs::read_to_string(common::root().join("scenarios/brass_bushing.yaml"))?;
    let cut = text
        .find("\ntrials:")
        .expect("the default scenario has trials");
    let end = text[cut + 1..]
        .find("\n\n")
        .map(|e| cut + 1 + e)
        .unwrap_or(text.len());
    let no_trials = format!("{}{}", &text[..cut], &text[end..])
        .replace("../sim/", &format!("{}/sim/", common::root().display()));
    let p = tmp.path().join("notrials.yaml");
    std::fs::write(&p, no_trials)?;
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "run",
        p.to_str().unwrap_or_default(),
        "--perception",
        "oracle",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("notrials.yaml") && err.contains("trials") && err.lines().count() == 1,
        "{err}"
    );
    // The pvnet perception without a dataset section, and a run without a camera.
    for (section, expect) in [("\ndataset:", "dataset"), ("\ncamera:", "camera")] {
        let cut = text
            .find(section)
            .expect("the default scenario has the section");
        let end = text[cut + 1..]
            .find("\n\n")
            .map(|e| cut + 1 + e)
            .unwrap_or(text.len());
        let cut_text = format!("{}{}", &text[..cut], &text[end..])
            .replace("../sim/", &format!("{}/sim/", common::root().display()));
        let p = tmp.path().join(format!("no{expect}.yaml"));
        std::fs::write(&p, cut_text)?;
        let (code, _, err) = simrig(&[
            "--recordings",
            &rec,
            "--no-rrd",
            "run",
            p.to_str().unwrap_or_default(),
            "--trials",
            "1",
        ]);
        assert_eq!(code, 2, "{err}");
        // (teaching and fitting log their progress first; the failure is one line)
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{err}");
        assert!(
            errors[0].contains(&format!("no{expect}.yaml"))
                && errors[0].contains(expect)
                && errors[0].contains("missing"),
            "{err}"
        );
    }
    // A shard index out of range.
    let s = scenario(tmp.path(), "ok", &[]);
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "run",
        s.to_str().unwrap_or_default(),
        "--shard",
        "2/2",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("shard `2/2`"), "{err}");
    // Merging something that is not a report.
    let junk = tmp.path().join("junk.json");
    std::fs::write(&junk, "{\"format\": 3}")?;
    let (code, _, err) = simrig(&["merge", junk.to_str().unwrap_or_default()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("junk.json") && err.contains("not a simrig report"),
        "{err}"
    );
    Ok(())
}

/// Starts simrig without waiting (for runs that overlap).
fn spawn_simrig(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_simrig"))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start simrig")
}

fn finish(child: std::process::Child) -> (i32, String) {
    let out = child.wait_with_output().expect("wait for simrig");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every trial MCAP in `dir` reads back to its end (summary, footer and all).
fn trial_mcaps_are_complete(dir: &Path) -> anyhow::Result<usize> {
    let mut n = 0;
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        assert!(!name.ends_with(".partial"), "left behind: {}", p.display());
        if name.ends_with(".mcap") {
            let bytes = std::fs::read(&p)?;
            for m in MessageStream::new(&bytes)? {
                m?;
            }
            assert!(
                mcap::Summary::read(&bytes)?.is_some(),
                "{}: no summary",
                p.display()
            );
            n += 1;
        }
    }
    Ok(n)
}

#[test]
fn shards_started_at_once_on_an_empty_volume_build_once_and_merge_to_the_whole_run()
-> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "k8s", &[]);
    let s = s.to_string_lossy().to_string();
    let args = |shard: &'static str, out: &str| -> Vec<String> {
        [
            "--recordings",
            &rec,
            "--no-rrd",
            "run",
            &s,
            "--trials",
            "4",
            "--perception",
            "oracle",
            "--shard",
            shard,
            "--out",
        ]
        .iter()
        .map(|a| a.to_string())
        .chain([tmp.path().join(out).to_string_lossy().to_string()])
        .collect()
    };
    let a0 = args("0/2", "s0");
    let a1 = args("1/2", "s1");
    let c0 = spawn_simrig(&a0.iter().map(String::as_str).collect::<Vec<_>>());
    let c1 = spawn_simrig(&a1.iter().map(String::as_str).collect::<Vec<_>>());
    let (code0, err0) = finish(c0);
    let (code1, err1) = finish(c1);
    assert!(code0 == 0 || code0 == 1, "shard 0: {err0}");
    assert!(code1 == 0 || code1 == 1, "shard 1: {err1}");
    // Both found the same demonstration (one taught it, the other waited and reused it).
    let r0 = read_report(&tmp.path().join("s0/report.json"))?;
    let r1 = read_report(&tmp.path().join("s1/report.json"))?;
    assert_eq!(r0.artefacts, r1.artefacts);
    assert!(
        (err0 + &err1).contains("waiting for it"),
        "one shard should have waited for the other's artefacts"
    );
    let (code, _, err) = simrig(&[
        "merge",
        &tmp.path().join("s0/report.json").to_string_lossy(),
        &tmp.path().join("s1/report.json").to_string_lossy(),
        "--out",
        &tmp.path().join("m").to_string_lossy(),
    ]);
    assert!(code == 0 || code == 1, "{err}");
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        &s,
        "--trials",
        "4",
        "--perception",
        "oracle",
        "--out",
        &tmp.path().join("whole").to_string_lossy(),
    ]);
    assert!(code == 0 || code == 1, "{err}");
    assert_eq!(
        without_timing(read_report(&tmp.path().join("m/report.json"))?),
        without_timing(read_report(&tmp.path().join("whole/report.json"))?),
        "the merged shards differ from the whole run"
    );
    Ok(())
}

#[test]
fn two_runs_on_one_folder_take_turns_and_identical_runs_write_identical_files() -> anyhow::Result<()>
{
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "twice", &[]);
    let s = s.to_string_lossy().to_string();
    let out = tmp.path().join("out").to_string_lossy().to_string();
    let args = [
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        &s,
        "--trials",
        "2",
        "--perception",
        "oracle",
        "--out",
        &out,
    ];
    // Build the artefacts first so that both runs spend their time on trials.
    let (code, _, err) = simrig(&args);
    assert!(code == 0 || code == 1, "{err}");
    let first: Vec<Vec<u8>> = (0..2)
        .map(|k| std::fs::read(tmp.path().join(format!("out/trial_{k}.mcap"))))
        .collect::<Result<_, _>>()?;
    let c0 = spawn_simrig(&args);
    let c1 = spawn_simrig(&args);
    let (code0, err0) = finish(c0);
    let (code1, err1) = finish(c1);
    assert!(code0 == 0 || code0 == 1, "run 0: {err0}");
    assert!(code1 == 0 || code1 == 1, "run 1: {err1}");
    let report = read_report(&tmp.path().join("out/report.json"))?;
    assert_eq!(report.trials.len(), 2);
    assert_eq!(trial_mcaps_are_complete(&tmp.path().join("out"))?, 2);
    // Same scenario and seed: the same bytes, summary section included.
    for (k, bytes) in first.iter().enumerate() {
        assert!(
            std::fs::read(tmp.path().join(format!("out/trial_{k}.mcap")))? == *bytes,
            "trial_{k}.mcap differs between identical runs"
        );
    }
    Ok(())
}

#[test]
fn a_write_error_mid_run_ends_it_with_exit_2_naming_the_file() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "full", &[]);
    let s = s.to_string_lossy().to_string();
    let out = tmp.path().join("out");
    // Artefacts first, without a limit.
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        &s,
        "--trials",
        "1",
        "--perception",
        "oracle",
        "--no-mcap",
    ]);
    assert!(code == 0 || code == 1, "{err}");
    // Then a run whose files may not grow past 64 KiB: writes fail as on a full disk (EFBIG;
    // SIGXFSZ ignored so that the write returns the error instead of killing the process).
    for extra in [&["--no-rrd"][..], &[][..]] {
        let cmd = "trap '' XFSZ; ulimit -f 64; exec \"$0\" \"$@\"".to_string();
        let start = std::time::Instant::now();
        let o = Command::new("bash")
            .arg("-c")
            .arg(cmd)
            .arg(env!("CARGO_BIN_EXE_simrig"))
            .args(["--recordings", &rec])
            .args(extra)
            .args([
                "run",
                &s,
                "--trials",
                "3",
                "--perception",
                "oracle",
                "--out",
            ])
            .arg(&out)
            .env("XDG_RUNTIME_DIR", "/tmp")
            .output()?;
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        let last = err.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error: ") && (last.contains(".mcap") || last.contains(".rrd")),
            "{extra:?}: {err}"
        );
        assert!(
            start.elapsed().as_secs() < 120,
            "took {:?}",
            start.elapsed()
        );
        assert!(
            !out.join("report.json").exists(),
            "a report for a run that failed"
        );
        for e in std::fs::read_dir(&out)? {
            let name = e?.file_name().to_string_lossy().to_string();
            assert!(!name.ends_with(".partial"), "left behind: {name}");
        }
    }
    Ok(())
}

#[test]
fn a_task_taught_in_grasp_frames_runs_like_the_one_taught_in_part_frames() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    // The default task, its waypoints relative to the bushing's grasp point (24 mm up its axis)
    // instead of its base: the same tool poses, in terms that carry over to another part.
    let s = scenario(
        tmp.path(),
        "grasp_frames",
        &[
            (
                "frame: part,  position: [0.0, 0.0, 0.10]",
                "frame: grasp, position: [0.0, 0.0, 0.076]",
            ),
            (
                "frame: part,  position: [0.0, 0.0, 0.024]",
                "frame: grasp, position: [0.0, 0.0, 0.0]",
            ),
            (
                "frame: part,  position: [0.0, 0.0, 0.12]",
                "frame: grasp, position: [0.0, 0.0, 0.096]",
            ),
            (
                "frame: place, position: [0.0, 0.0, 0.12]",
                "frame: place_grasp, position: [0.0, 0.0, 0.096]",
            ),
            (
                "frame: place, position: [0.0, 0.0, 0.0255]",
                "frame: place_grasp, position: [0.0, 0.0, 0.0015]",
            ),
            (
                "frame: place, position: [0.0, 0.0, 0.12]",
                "frame: place_grasp, position: [0.0, 0.0, 0.096]",
            ),
        ],
    );
    let (code, out, err) = simrig(&[
        "--recordings",
        &rec,
        "--no-rrd",
        "run",
        &s.to_string_lossy(),
        "--trials",
        "3",
        "--perception",
        "oracle",
        "--no-mcap",
        "--out",
        &tmp.path().join("out").to_string_lossy(),
    ]);
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    let r = read_report(&tmp.path().join("out/report.json"))?;
    assert_eq!(r.summary.grasps, 3, "{:?}", r.summary);
    assert_eq!(r.summary.places, 3, "{:?}", r.summary);
    Ok(())
}

#[test]
fn a_sequential_run_stops_when_decided_the_same_for_any_job_count() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(
        tmp.path(),
        "seq",
        &[(
            "  success_rate: 0.85          # grasped, carried and placed\n  grasp_success_rate: 0.9",
            "  success_rate: 0.5\n  confidence: 0.95",
        )],
    );
    let run = |jobs: &str, out: &str| -> anyhow::Result<Report> {
        let args = ["--trials", "20", "--until-decided", "--jobs", jobs];
        let stdout = oracle_run(&rec, &s, &tmp.path().join(out), &args);
        assert!(stdout.contains("by the sequential test"), "{stdout}");
        Ok(read_report(&tmp.path().join(out).join("report.json"))?)
    };
    let one = run("1", "one")?;
    let two = run("2", "two")?;
    assert_eq!(
        without_timing(one.clone()),
        without_timing(two),
        "--jobs 2 decided otherwise"
    );
    let gate = one.gate.as_ref().expect("gate");
    let stop = gate.sequential.as_ref().expect("decided");
    assert!(stop.decided_after < 20, "{stop:?}");
    assert_eq!(one.trials.len(), stop.decided_after);
    assert_eq!(gate.passed, stop.passed);
    // Only the decided trials' MCAPs remain, whatever the workers ran past the verdict.
    for dir in ["one", "two"] {
        assert_eq!(
            trial_mcaps_are_complete(&tmp.path().join(dir))?,
            stop.decided_after
        );
    }
    // Without a confidence level there is nothing to decide at.
    let bare = scenario(tmp.path(), "bare", &[]);
    let (code, _, err) = simrig(&[
        "--recordings",
        &rec,
        "run",
        bare.to_str().unwrap_or_default(),
        "--until-decided",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("pass_criteria.confidence"), "{err}");
    Ok(())
}

#[test]
fn perturbed_reruns_report_flaky_trials_deterministically_and_record_nothing() -> anyhow::Result<()>
{
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(tmp.path(), "flaky", &[]);
    let run = |out: &str| -> anyhow::Result<Report> {
        let args = ["--trials", "3", "--perturb", "2"];
        let stdout = oracle_run(&rec, &s, &tmp.path().join(out), &args);
        assert!(stdout.contains("perturbed reruns each"), "{stdout}");
        Ok(read_report(&tmp.path().join(out).join("report.json"))?)
    };
    let a = run("a")?;
    let f = a.flakiness.clone().expect("a flakiness check");
    assert_eq!(f.reruns, 2);
    assert!(
        f.flaky.iter().all(|(t, n)| *t < 3 && (1..=2).contains(n)),
        "{f:?}"
    );
    assert_eq!(
        without_timing(run("b")?),
        without_timing(a),
        "reruns are seeded"
    );
    // The reruns write no trial MCAPs of their own: the run's three only.
    assert_eq!(trial_mcaps_are_complete(&tmp.path().join("a"))?, 3);
    Ok(())
}

#[test]
fn bad_options_of_the_ci_verbs_are_one_clear_line() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let rec = tmp.path().join("rec").to_string_lossy().to_string();
    let s = scenario(
        tmp.path(),
        "opts",
        &[(
            "  success_rate: 0.85          # grasped, carried and placed",
            "  success_rate: 0.85\n  confidence: 0.95",
        )],
    );
    let s = s.to_str().unwrap_or_default();
    let fails = |args: &[&str], mention: &str| {
        let (code, _, err) = simrig(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(mention) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    };
    let run = ["--recordings", &rec, "run", s, "--perception", "oracle"];
    let with = |extra: &[&'static str]| -> Vec<&str> { [&run[..], extra].concat() };
    fails(
        &with(&["--until-decided", "--shard", "0/2"]),
        "not with --shard or --trial",
    );
    fails(&with(&["--jobs", "0"]), "--jobs");
    fails(&with(&["--perturb", "101"]), "--perturb");
    // Two reports of different scenarios are not compared.
    let out = tmp.path().join("base");
    oracle_run(&rec, Path::new(s), &out, &["--trials", "2"]);
    let base = out.join("report.json");
    let mut other = read_report(&base)?;
    other.scenario_hash = "another version".into();
    let other_path = tmp.path().join("other.json");
    std::fs::write(&other_path, serde_json::to_string(&other)?)?;
    let (b, o) = (base.to_string_lossy(), other_path.to_string_lossy());
    fails(&["compare", &b, &o], "scenario_hash is");
    fails(
        &["compare", &b, &b, "--confidence", "1.5"],
        "expected a confidence in (0.5, 1)",
    );
    let (code, stdout, err) = simrig(&["compare", &b, &b]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("no significant regression"), "{stdout}");
    Ok(())
}
