//! Dynamic Movement Primitives: known answers, reproduction, generalisation, robust amplitude
//! scaling, phase stopping, goal changes, skills, Cartesian DMPs, and demonstrations that
//! cannot be used.

use rand::{Rng, SeedableRng};
use simrig::dmp::*;
use simrig::record::{JointStateMsg, McapRecorder, SubtaskMsg, Time, read_demo, topics};

/// A smooth 7-DoF demonstration: minimum-jerk from y0 to g plus a bump, sampled at `rate` Hz.
fn smooth_demo(duration: f64, rate: f64) -> Trajectory {
    let y0 = [0.1, -0.5, 1.0, 0.0, 0.7, -1.2, 0.3];
    let g = [0.9, 0.2, 0.4, 1.1, -0.3, -0.4, 1.5];
    let n = (duration * rate) as usize + 1;
    let mut d = Trajectory::default();
    for k in 0..n {
        let t = k as f64 / rate;
        let s = t / duration;
        let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let bump = (std::f64::consts::PI * s).sin().powi(2);
        d.t.push(t);
        d.y.push(
            (0..7)
                .map(|j| y0[j] + (g[j] - y0[j]) * mj + 0.15 * (j as f64 - 3.0) / 3.0 * bump)
                .collect(),
        );
    }
    d
}

fn params(scaling: Scaling, regression: Regression) -> DmpParams {
    DmpParams {
        n_basis: 50,
        scaling,
        regression,
        ..DmpParams::default()
    }
}

fn column(y: &[Vec<f64>], j: usize) -> Vec<f64> {
    y.iter().map(|r| r[j]).collect()
}

/// Rollout sampled at the demonstration's times (first `n` samples).
fn rollout_at_demo_times(dmp: &Dmp, demo: &Trajectory, y0: &[f64], g: &[f64]) -> Trajectory {
    let dt = demo.t[1] - demo.t[0];
    dmp.rollout(y0, &vec![0.0; y0.len()], g, demo.duration(), dt, 1e-5)
        .expect("rollout")
}

#[test]
fn unforced_dmp_follows_its_quintic_moving_goal_and_rests_at_the_goal() {
    let demo = smooth_demo(1.0, 200.0);
    let mut dmp = Dmp::fit(&[demo], DmpParams::default()).expect("fit");
    for w in &mut dmp.weights {
        w.fill(0.0);
    }
    dmp.gd_demo.fill(0.0);
    dmp.gdd_demo.fill(0.0);
    let (y0, g, tau) = (vec![0.3; 7], vec![-0.7; 7], 1.5);
    let r = dmp
        .rollout(&y0, &[0.0; 7], &g, tau, 0.005, 1e-9)
        .expect("rollout");
    // From rest to rest: the minimum-jerk polynomial y0 + (g − y0)(10s³ − 15s⁴ + 6s⁵), s = t/τ,
    // then the goal.
    for (t, y) in r.t.iter().zip(&r.y) {
        let s = (t / tau).min(1.0);
        let expect = y0[0] + (g[0] - y0[0]) * s.powi(3) * (10.0 - 15.0 * s + 6.0 * s * s);
        assert!(
            (y[0] - expect).abs() < 1e-9,
            "t = {t}: {} vs {expect}",
            y[0]
        );
    }
    assert!(r.t.last().is_some_and(|t| (t - tau).abs() < 0.006));
}

#[test]
fn fitted_dmp_reproduces_a_smooth_demonstration() {
    let demo = smooth_demo(2.0, 500.0);
    for regression in [
        Regression::Lwr,
        Regression::Ridge { lambda: 1e-8 },
        Regression::Trajectory { lambda: 1e-6 },
    ] {
        let dmp = Dmp::fit(
            std::slice::from_ref(&demo),
            params(Scaling::Travel, regression),
        )
        .expect("fit");
        let y0 = demo.y[0].clone();
        let g = demo.y.last().expect("samples").clone();
        let r = rollout_at_demo_times(&dmp, &demo, &y0, &g);
        for j in 0..7 {
            let range = column(&demo.y, j)
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max)
                - column(&demo.y, j)
                    .iter()
                    .cloned()
                    .fold(f64::INFINITY, f64::min);
            let n = demo.t.len().min(r.t.len());
            let rms = ((0..n)
                .map(|k| (r.y[k][j] - demo.y[k][j]).powi(2))
                .sum::<f64>()
                / n as f64)
                .sqrt();
            assert!(
                rms < 0.01 * range,
                "{regression:?} DoF {j}: RMS {rms} vs range {range}"
            );
            let end = r.y.last().expect("rollout")[j];
            assert!(
                (end - g[j]).abs() < 1e-4,
                "{regression:?} DoF {j}: ends {end}, goal {}",
                g[j]
            );
        }
    }
}

#[test]
fn generalises_to_100_random_starts_and_goals_keeping_the_shape() {
    let demo = smooth_demo(2.0, 250.0);
    let dmp = Dmp::fit(
        std::slice::from_ref(&demo),
        params(Scaling::Travel, Regression::Lwr),
    )
    .expect("fit");
    let (y0d, gd) = (demo.y[0].clone(), demo.y.last().expect("samples").clone());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    for trial in 0..100 {
        let y0: Vec<f64> = (0..7).map(|_| rng.random_range(-2.8..2.8)).collect();
        let g: Vec<f64> = y0
            .iter()
            .map(|v| (v + rng.random_range(-1.5..1.5_f64)).clamp(-3.0, 3.0))
            .collect();
        let r = rollout_at_demo_times(&dmp, &demo, &y0, &g);
        for j in 0..7 {
            // At τ (the demonstration's last sample time) the goal is reached.
            let at_tau = r.y[demo.t.len() - 1][j];
            assert!(
                (at_tau - g[j]).abs() < 1e-4,
                "trial {trial} DoF {j} is at {at_tau} at τ, goal {}",
                g[j]
            );
            // The demonstration is minimum-jerk plus a bump of amplitude a: the new motion is
            // minimum-jerk to the new goal plus the bump scaled by |g − y0| / |g_demo − y0_demo|
            // up to 1: shrunk for a shorter move, never amplified, never mirrored.
            let a = 0.15 * (j as f64 - 3.0) / 3.0;
            let scale = ((g[j] - y0[j]) / (gd[j] - y0d[j])).abs().min(1.0);
            let n = demo.t.len();
            let worst = (0..n)
                .map(|k| {
                    let s = demo.t[k] / demo.duration();
                    let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                    let bump = (std::f64::consts::PI * s).sin().powi(2);
                    let expect = y0[j] + (g[j] - y0[j]) * mj + a * scale * bump;
                    (r.y[k][j] - expect).abs()
                })
                .fold(0.0, f64::max);
            let size = (g[j] - y0[j]).abs() + a.abs() * scale;
            assert!(
                worst < 0.01 * size + 1e-4,
                "trial {trial} DoF {j}: {worst} from the shape kept"
            );
        }
        // Smooth: no velocity jump between samples.
        for k in 1..r.yd.len() {
            for j in 0..7 {
                assert!(
                    (r.yd[k][j] - r.yd[k - 1][j]).abs() < 0.5,
                    "trial {trial}: velocity jump at sample {k}"
                );
            }
        }
    }
}

/// A demonstration that goes out and comes back (g ≈ y0): one DoF, amplitude 1.
fn excursion_demo() -> Trajectory {
    let mut d = Trajectory::default();
    for k in 0..=400 {
        let t = k as f64 / 200.0;
        d.t.push(t);
        d.y.push(vec![
            (std::f64::consts::PI * t / 2.0).sin().powi(2) + 0.001 * t / 2.0,
        ]);
    }
    d
}

#[test]
fn robust_scaling_does_not_blow_up_or_mirror_when_goal_is_near_start() {
    let demo = excursion_demo();
    let peak = |r: &Trajectory| r.y.iter().map(|y| y[0]).fold(f64::NEG_INFINITY, f64::max);
    let trough = |r: &Trajectory| r.y.iter().map(|y| y[0]).fold(f64::INFINITY, f64::min);
    let robust = Dmp::fit(
        std::slice::from_ref(&demo),
        params(Scaling::Travel, Regression::Lwr),
    )
    .expect("fit");
    let classic = Dmp::fit(
        std::slice::from_ref(&demo),
        params(Scaling::GoalDistance, Regression::Lwr),
    )
    .expect("fit");
    // New goal 10× further than the demonstrated 1 mm, and one on the other side.
    for g in [0.01, -0.001] {
        let r = robust
            .rollout(&[0.0], &[0.0], &[g], 2.0, 0.005, 1e-5)
            .expect("rollout");
        assert!(
            peak(&r) <= 1.0 * 1.05 + g.max(0.0),
            "robust scaling overshoots: peak {}",
            peak(&r)
        );
        assert!(
            peak(&r) > 0.9,
            "robust scaling keeps the excursion: peak {}",
            peak(&r)
        );
        assert!(
            trough(&r) > -0.05 + g.min(0.0),
            "robust scaling mirrored the motion: trough {}",
            trough(&r)
        );
        assert!((r.y.last().expect("rollout")[0] - g).abs() < 1e-4);
        let c = classic
            .rollout(&[0.0], &[0.0], &[g], 2.0, 0.005, 1e-5)
            .expect("rollout");
        if g > 0.0 {
            assert!(
                peak(&c) > 5.0,
                "Ijspeert 2013 scaling amplifies a 10x goal change: peak {}",
                peak(&c)
            );
        } else {
            assert!(
                trough(&c) < -0.5,
                "Ijspeert 2013 scaling mirrors for an opposite goal: trough {}",
                trough(&c)
            );
        }
    }
}

#[test]
fn phase_stops_while_the_robot_is_held_and_resumes_when_released() {
    let demo = smooth_demo(2.0, 250.0);
    let dmp = Dmp::fit(std::slice::from_ref(&demo), DmpParams::default()).expect("fit");
    let (y0, g) = (demo.y[0].clone(), demo.y.last().expect("samples").clone());
    let mut free = dmp.start(&y0, &[0.0; 7], &g, 2.0).expect("start");
    let mut held = dmp.start(&y0, &[0.0; 7], &g, 2.0).expect("start");
    let dt = 0.002;
    let mut marks = Vec::new();
    for k in 1..=1000 {
        free.step(dt, Some(&free.y.clone()));
        held.step(dt, Some(&y0)); // the robot does not move
        if k == 500 || k == 1000 {
            marks.push((free.x, held.x));
        }
    }
    // Once the plan is ahead of the held robot, the phase (in log terms, its clock) stands
    // nearly still: compare the progress from 1 s to 2 s.
    let free_progress = (marks[0].0 / marks[1].0).ln();
    let held_progress = (marks[0].1 / marks[1].1).ln();
    assert!(
        held_progress < 0.05 * free_progress,
        "held phase clock ran {held_progress} vs free {free_progress} from 1 s to 2 s"
    );
    assert!(held.slowdown() > 20.0, "slowdown {}", held.slowdown());
    // Released: the robot follows again and the DMP finishes at the goal.
    for _ in 0..5000 {
        let y = held.y.clone();
        held.step(dt, Some(&y));
    }
    assert!(held.converged(1e-4), "released DMP reaches the goal");
}

#[test]
fn goal_change_during_execution_is_smooth_and_reached() {
    let demo = smooth_demo(2.0, 250.0);
    let dmp = Dmp::fit(std::slice::from_ref(&demo), DmpParams::default()).expect("fit");
    let (y0, g) = (demo.y[0].clone(), demo.y.last().expect("samples").clone());
    let mut r = dmp.start(&y0, &[0.0; 7], &g, 2.0).expect("start");
    let dt = 0.002;
    let mut last_v = r.velocity();
    let mut max_dv: f64 = 0.0;
    let new_goal: Vec<f64> = g.iter().map(|v| v + 0.4).collect();
    for k in 0..3000 {
        if k == 400 {
            r.set_goal(&new_goal);
        }
        r.step(dt, None);
        let v = r.velocity();
        max_dv = max_dv.max(
            v.iter()
                .zip(&last_v)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max),
        );
        last_v = v;
    }
    assert!(
        max_dv < 0.05,
        "velocity jumped by {max_dv} in one 2 ms step"
    );
    for (y, g) in r.y.iter().zip(&new_goal) {
        assert!((y - g).abs() < 1e-4);
    }
}

#[test]
fn skill_segments_chain_with_continuous_velocity() {
    // Three sub-tasks that each start and end at rest, as a demonstrator's do at waypoints.
    let a = smooth_demo(1.0, 200.0);
    let shift = |d: &Trajectory, by: &[f64], k: f64| Trajectory {
        t: d.t.clone(),
        y: d.y
            .iter()
            .map(|r| {
                r.iter()
                    .zip(by)
                    .map(|(v, b)| b + k * (v - d.y[0][0]))
                    .collect()
            })
            .collect(),
        ..Default::default()
    };
    let s1 = a.clone();
    let s2 = shift(&a, s1.y.last().expect("s1"), -0.5);
    let s3 = shift(&a, s2.y.last().expect("s2"), 0.8);
    let demo = s1.clone();
    let segs = vec![
        ("approach".to_string(), vec![s1]),
        ("grasp".to_string(), vec![s2]),
        ("lift".to_string(), vec![s3]),
    ];
    let names: Vec<String> = (0..7).map(|j| format!("j{j}")).collect();
    let skill: Skill = Skill::fit(names, &segs, DmpParams::default()).expect("fit");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..10 {
        let goals: Vec<Vec<f64>> = skill
            .demo_goals()
            .iter()
            .map(|g| g.iter().map(|v| v + rng.random_range(-0.3..0.3)).collect())
            .collect();
        let plan = skill
            .plan(&demo.y[0], &[0.0; 7], &goals, 1.0, 0.005, 1e-4)
            .expect("plan");
        for k in 1..plan.t.len() {
            assert!(plan.t[k] > plan.t[k - 1]);
            if plan.segment[k] != plan.segment[k - 1] {
                let dv = plan.yd[k]
                    .iter()
                    .zip(&plan.yd[k - 1])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                let dy = plan.y[k]
                    .iter()
                    .zip(&plan.y[k - 1])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    dv < 0.05 && dy < 0.01,
                    "jump at the boundary into segment {}: dv {dv}, dy {dy}",
                    plan.segment[k]
                );
                // The previous segment reached its goal.
                let prev = plan.segment[k - 1];
                for (y, g) in plan.y[k - 1].iter().zip(&goals[prev]) {
                    assert!((y - g).abs() < 1e-3);
                }
            }
        }
        let end = plan.y.last().expect("plan");
        for (y, g) in end.iter().zip(goals.last().expect("goals")) {
            assert!((y - g).abs() < 1e-4);
        }
    }
}

#[test]
fn cartesian_dmp_reaches_position_and_orientation_goals() {
    use nalgebra::{UnitQuaternion, Vector3};
    let n = 401;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.005).collect();
    // Minimum-jerk timing: the demonstration starts and ends at rest.
    let s = |t: f64| {
        let u = t / 2.0;
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    };
    let pos: Vec<Vector3<f64>> = t
        .iter()
        .map(|&t| {
            Vector3::new(
                0.4 + 0.2 * s(t),
                0.1 * (std::f64::consts::PI * s(t)).sin(),
                0.3 - 0.1 * s(t),
            )
        })
        .collect();
    let rot: Vec<UnitQuaternion<f64>> = t
        .iter()
        .map(|&t| UnitQuaternion::from_euler_angles(0.6 * s(t), -0.4 * s(t), 1.0 * s(t)))
        .collect();
    let dmp = CartesianDmp::fit(&t, &pos, &rot, DmpParams::default()).expect("fit");
    let start = CartesianState {
        position: pos[0],
        orientation: rot[0],
    };
    for goal in [
        CartesianState {
            position: pos[n - 1],
            orientation: rot[n - 1],
        },
        CartesianState {
            position: pos[n - 1] + Vector3::new(0.05, -0.1, 0.02),
            orientation: UnitQuaternion::from_euler_angles(0.1, 0.4, -0.3),
        },
    ] {
        let out = dmp
            .rollout(&start, &goal, 2.0, 0.005, 4.0)
            .expect("rollout");
        let end = out.last().expect("rollout");
        assert!(
            (end.position - goal.position).norm() < 1e-3,
            "position error {}",
            (end.position - goal.position).norm()
        );
        assert!(
            end.orientation.angle_to(&goal.orientation) < 1e-3,
            "orientation error {}",
            end.orientation.angle_to(&goal.orientation)
        );
        assert!(
            out.iter()
                .all(|s| (s.orientation.quaternion().norm() - 1.0).abs() < 1e-9)
        );
    }
    // Reproduction of the demonstrated orientation path.
    let out = dmp
        .rollout(
            &start,
            &CartesianState {
                position: pos[n - 1],
                orientation: rot[n - 1],
            },
            2.0,
            0.005,
            2.0,
        )
        .expect("rollout");
    let worst = (0..n)
        .map(|k| out[k].orientation.angle_to(&rot[k]))
        .fold(0.0, f64::max);
    assert!(worst < 0.02, "orientation reproduction error {worst} rad");
}

// ---- demonstrations that cannot be used ----

fn write_demo(
    path: &std::path::Path,
    samples: &[(f64, Vec<f64>)],
    markers: bool,
) -> anyhow::Result<()> {
    let mut rec = McapRecorder::create(path)?;
    rec.add_channel(topics::JOINT_STATES, "simrig.JointState")?;
    rec.add_channel(topics::SUBTASK, "simrig.SubtaskMarker")?;
    let end = samples.last().map(|s| s.0).unwrap_or(0.0);
    if markers {
        rec.write(
            topics::SUBTASK,
            0.0,
            &SubtaskMsg {
                timestamp: Time::from_secs(0.0),
                subtask: "move".into(),
                event: "begin".into(),
            },
        )?;
    }
    for (t, q) in samples {
        let msg = JointStateMsg {
            timestamp: Time::from_secs(*t),
            name: vec!["a".into(), "b".into()],
            position: q.clone(),
            velocity: vec![0.0; 2],
            effort: vec![0.0; 2],
        };
        rec.write(topics::JOINT_STATES, *t, &msg)?;
    }
    if markers {
        rec.write(
            topics::SUBTASK,
            end,
            &SubtaskMsg {
                timestamp: Time::from_secs(end),
                subtask: "move".into(),
                event: "end".into(),
            },
        )?;
    }
    rec.finish()?;
    Ok(())
}

#[test]
fn unusable_demonstrations_are_clear_errors() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let good: Vec<(f64, Vec<f64>)> = (0..50)
        .map(|k| (k as f64 * 0.01, vec![k as f64 * 0.01, 0.5]))
        .collect();
    let p = dir.path().join("good.mcap");
    write_demo(&p, &good, true)?;
    assert_eq!(read_demo(&p)?.subtasks.len(), 1);

    // (name, samples (t, q), with markers, the error expected)
    type Case<'a> = (&'a str, Vec<(f64, Vec<f64>)>, bool, &'a str);
    let cases: Vec<Case> = vec![
        ("no_markers", good.clone(), false, "no sub-task markers"),
        (
            "nan",
            good.iter()
                .enumerate()
                .map(|(k, (t, q))| {
                    (
                        *t,
                        if k == 20 {
                            vec![f64::NAN, 0.5]
                        } else {
                            q.clone()
                        },
                    )
                })
                .collect(),
            true,
            "not finite",
        ),
        (
            "time_back",
            good.iter()
                .enumerate()
                .map(|(k, (t, q))| (if k == 30 { 0.05 } else { *t }, q.clone()))
                .collect(),
            true,
            "not strictly increasing",
        ),
        (
            "few",
            good[..4].to_vec(),
            true,
            "only 4 joint-state samples",
        ),
    ];
    for (name, samples, markers, expect) in cases {
        let p = dir.path().join(format!("{name}.mcap"));
        write_demo(&p, &samples, markers)?;
        let err = read_demo(&p).expect_err(name).to_string();
        assert!(
            err.contains(expect) && err.contains(&format!("{name}.mcap")),
            "{name}: {err}"
        );
    }
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, b"this is not an mcap file at all")?;
    let err = read_demo(&garbage).expect_err("garbage").to_string();
    assert!(err.contains("not a readable MCAP"), "{err}");
    // The maths rejects the same problems without any file.
    let mut d = smooth_demo(1.0, 100.0);
    d.y[10][2] = f64::NAN;
    assert!(matches!(
        Dmp::fit(&[d], DmpParams::default()),
        Err(DmpError::NonFinite { index: 10, dof: 2 })
    ));
    let mut d = smooth_demo(1.0, 100.0);
    d.t[5] = d.t[4];
    assert!(matches!(
        Dmp::fit(&[d], DmpParams::default()),
        Err(DmpError::NonMonotoneTime { index: 5, .. })
    ));
    let mut d = smooth_demo(1.0, 100.0);
    d.t.truncate(5);
    d.y.truncate(5);
    assert!(matches!(
        Dmp::fit(&[d], DmpParams::default()),
        Err(DmpError::TooFewSamples { got: 5, .. })
    ));
    Ok(())
}

#[test]
fn learns_from_several_demonstrations() {
    // Two demonstrations with different amplitudes of the same shape: the fit reproduces each
    // when scaled to its own start and goal.
    let a = smooth_demo(2.0, 250.0);
    let mut b = a.clone();
    for row in &mut b.y {
        for v in row.iter_mut() {
            *v *= 1.3;
        }
    }
    let dmp = Dmp::fit(
        &[a.clone(), b.clone()],
        params(Scaling::GoalDistance, Regression::Lwr),
    )
    .expect("fit");
    for d in [&a, &b] {
        let r = rollout_at_demo_times(&dmp, d, &d.y[0], d.y.last().expect("samples"));
        let n = d.t.len().min(r.t.len());
        for j in 0..7 {
            let rms =
                ((0..n).map(|k| (r.y[k][j] - d.y[k][j]).powi(2)).sum::<f64>() / n as f64).sqrt();
            assert!(rms < 0.02, "DoF {j}: RMS {rms}");
        }
    }
}

#[test]
fn temporal_scaling_replays_the_same_path_slower() {
    let demo = smooth_demo(2.0, 250.0);
    let dmp = Dmp::fit(std::slice::from_ref(&demo), DmpParams::default()).expect("fit");
    let (y0, g) = (demo.y[0].clone(), demo.y.last().expect("samples").clone());
    let fast = dmp
        .rollout(&y0, &[0.0; 7], &g, 2.0, 0.004, 1e-9)
        .expect("rollout");
    let slow = dmp
        .rollout(&y0, &[0.0; 7], &g, 4.0, 0.008, 1e-9)
        .expect("rollout");
    // With τ doubled, the state at 2t equals the state at t, and velocities halve.
    for k in (0..500).step_by(25) {
        for j in 0..7 {
            assert!(
                (slow.y[k][j] - fast.y[k][j]).abs() < 1e-4,
                "sample {k} DoF {j}: {} vs {}",
                slow.y[k][j],
                fast.y[k][j]
            );
            assert!((slow.yd[k][j] - fast.yd[k][j] / 2.0).abs() < 1e-3);
        }
    }
}

#[test]
fn a_skill_plans_through_a_segment_whose_duration_is_not_a_whole_number_of_samples() {
    // τ / dt = 2.3000000000000003 / 0.02 rounds up to 116 samples: the last one used to
    // repeat τ, a zero step that turned the plan into NaN from there on.
    let demo = smooth_demo(1.0, 100.0);
    let dmp = Dmp::fit(std::slice::from_ref(&demo), DmpParams::default()).expect("fit");
    let times = [0.0, 0.5, 0.5, 1.0];
    let r = dmp
        .rollout_at(&demo.y[0], &[0.0; 7], demo.y.last().unwrap(), 1.0, &times)
        .expect("rollout");
    assert_eq!(r.y.len(), times.len());
    assert!(r.y.iter().flatten().all(|v| v.is_finite()), "{:?}", r.y);
    assert_eq!(r.y[1], r.y[2], "a repeated time is the same state");
    let back = Trajectory {
        t: demo.t.clone(),
        y: demo.y.iter().rev().cloned().collect(),
        ..Trajectory::default()
    };
    let names = (0..7).map(|j| format!("j{j}")).collect();
    let segments = [
        ("there".to_string(), vec![demo.clone()]),
        ("back".to_string(), vec![back]),
    ];
    let skill = Skill::fit(names, &segments, DmpParams::default()).expect("skill");
    let goals = vec![demo.y.last().unwrap().clone(), demo.y[0].clone()];
    let plan = skill
        .plan(
            &demo.y[0],
            &[0.0; 7],
            &goals,
            2.3000000000000003,
            0.02,
            1e-3,
        )
        .expect("plan");
    assert!(plan.y.iter().flatten().all(|v| v.is_finite()));
    assert!(
        plan.t.windows(2).all(|w| w[1] > w[0]),
        "times strictly increase"
    );
}
