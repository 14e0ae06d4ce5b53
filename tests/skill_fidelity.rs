//! DMP fidelity on the default scenario's demonstration: the reproduction error `skill.json`
//! records is what an independent rollout (NumPy/SciPy, reading demo.mcap with the official
//! reader) measures, within 0.5 % of every joint's range, each sub-task's goal reached at its
//! demonstrated duration, moved goals keep the taught excursion, and the fit is no worse than the
//! PyPI movement_primitives package's fitted to the same demonstration.

mod common;

use rand::{Rng, SeedableRng};
use simrig::record::read_demo;
use simrig::stages::{FitOptions, SkillFile, TeachOptions, dmp_params, fit, segment_demo, teach};
use std::path::PathBuf;

/// Teaches and fits the default scenario into `dir`: (skill file, demo.mcap, skill.json).
fn taught_and_fitted(dir: &std::path::Path) -> (SkillFile, PathBuf, PathBuf) {
    let scenario = common::default_scenario();
    let teach_opts = TeachOptions {
        recordings_root: dir.to_path_buf(),
        write_rrd: false,
        progress: false,
        interrupt: None,
    };
    teach(&scenario, &teach_opts).expect("teach");
    let fit_opts = FitOptions {
        recordings_root: dir.to_path_buf(),
        write_rrd: false,
    };
    let out = fit(&scenario, &fit_opts).expect("fit");
    let demo = dir.join("brass_bushing/demo.mcap");
    (out.skill, demo, out.skill_path)
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn recorded_reproduction_is_what_an_independent_rollout_measures_and_is_within_half_a_percent() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (skill, demo, path) = taught_and_fitted(dir.path());
    let reference = common::run_reference("dmp_reproduction.py", &[&demo, &path]);
    let r = &skill.reproduction;
    let ranges = &r.joint_ranges;
    for (j, (ours, theirs)) in r.rms.iter().zip(floats(&reference["rms"])).enumerate() {
        assert!(
            (ours - theirs).abs() <= 1e-6 * ranges[j],
            "joint {j}: recorded RMS {ours}, independent rollout {theirs}"
        );
        assert!(
            *ours <= 0.005 * ranges[j],
            "joint {j}: RMS {ours} is over 0.5 % of its range {}",
            ranges[j]
        );
    }
    let subtasks = reference["subtasks"].as_array().expect("subtasks");
    assert_eq!(subtasks.len(), r.subtasks.len());
    for (ours, theirs) in r.subtasks.iter().zip(subtasks) {
        for (j, (e, e_ref)) in ours
            .goal_error
            .iter()
            .zip(floats(&theirs["goal_error"]))
            .enumerate()
        {
            assert!(
                *e <= 0.001 * ranges[j] && e_ref <= 0.001 * ranges[j],
                "`{}` joint {j}: {e} ({e_ref} independently) from its goal at τ, range {}",
                ours.name,
                ranges[j]
            );
        }
    }
}

#[test]
fn goals_moved_by_ten_percent_of_range_keep_the_taught_excursion() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (file, demo_path, _) = taught_and_fitted(dir.path());
    let demo = read_demo(&demo_path).expect("demo");
    let joints: Vec<usize> = file
        .skill
        .joint_names
        .iter()
        .map(|n| demo.joint_names.iter().position(|d| d == n).expect("joint"))
        .collect();
    let half = dmp_params(&common::default_scenario()).smoothing_half_window;
    let segments = segment_demo(&demo, &joints, half);
    let ranges = &file.reproduction.joint_ranges;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    for trial in 0..100 {
        for (seg, (name, taught)) in file.skill.segments.iter().zip(&segments) {
            let d = &seg.dmp;
            let delta: Vec<f64> = ranges
                .iter()
                .map(|r| rng.random_range(-0.1..0.1) * r)
                .collect();
            let g: Vec<f64> = d.g_demo.iter().zip(&delta).map(|(g, e)| g + e).collect();
            let r = d
                .rollout(&d.y0_demo, &d.yd0_demo, &g, d.tau_demo, 0.01, 1e-6)
                .expect("rollout");
            for j in 0..g.len() {
                let column = taught.y.iter().map(|y| y[j]);
                let lo = column.clone().fold(f64::INFINITY, f64::min);
                let hi = column.fold(f64::NEG_INFINITY, f64::max);
                let (lo, hi) = (lo.min(lo + delta[j]), hi.max(hi + delta[j]));
                let margin = 0.02 * ranges[j];
                for (t, y) in r.t.iter().zip(&r.y) {
                    assert!(
                        y[j] >= lo - margin && y[j] <= hi + margin,
                        "trial {trial} `{name}` joint {j} at {t:.2} s: {} outside the taught [{lo}, {hi}] by more than 2 % of range",
                        y[j]
                    );
                }
                let k =
                    r.t.partition_point(|t| *t < d.tau_demo - 1e-9)
                        .min(r.t.len() - 1);
                assert!(
                    (r.y[k][j] - g[j]).abs() <= 0.001 * ranges[j],
                    "trial {trial} `{name}` joint {j}: {} from the moved goal at τ",
                    (r.y[k][j] - g[j]).abs()
                );
            }
        }
    }
}

#[test]
fn the_fit_is_no_worse_than_movement_primitives_on_every_joint() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (skill, demo, path) = taught_and_fitted(dir.path());
    let peer = common::run_reference("movement_primitives_fit.py", &[&demo, &path]);
    for (j, (ours, theirs)) in skill
        .reproduction
        .rms
        .iter()
        .zip(floats(&peer["rms"]))
        .enumerate()
    {
        assert!(
            *ours <= theirs,
            "joint {j}: simrig RMS {ours} vs movement_primitives {theirs}"
        );
    }
}
