//! A robot's joint-state messages as one time series at a fixed rate: joints renamed to the
//! URDF's, each joint's samples in stamp order (out-of-order messages sorted, duplicated stamps
//! dropped), linearly interpolated onto a common grid where every joint has samples, and gaps
//! longer than the limit refused.

use crate::record::BagJointState;
use std::collections::BTreeMap;

/// The resampled joint states.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The joints, in the order asked for (those of `optional` the bag lacks left out).
    pub names: Vec<String>,
    /// Sample times (s from the first, at the rate asked for).
    pub t: Vec<f64>,
    /// Positions per sample, in `names` order.
    pub q: Vec<Vec<f64>>,
    /// The stamp of time 0 (ns on the robot's clock).
    pub t0_ns: i64,
    /// Messages whose stamp was earlier than the one before them (per joint, the most).
    pub out_of_order: usize,
    /// Samples dropped because a joint already had one with the same stamp (the most per joint).
    pub duplicates: usize,
    /// The longest interval between two samples of one joint (s) and that joint.
    pub largest_gap: (f64, String),
}

/// One joint's samples: (stamp ns, position).
type Track = Vec<(i64, f64)>;

/// Resamples `states` at `rate` Hz. Every joint of `required` must be in the bag (after the
/// renames of `joint_map`, bag name to URDF name); those of `optional` are kept when present.
pub fn resample(
    states: &[BagJointState],
    joint_map: &BTreeMap<String, String>,
    required: &[String],
    optional: &[String],
    rate: f64,
    max_gap: f64,
) -> Result<Series, String> {
    let (mut tracks, seen) = tracks(states, joint_map, required, optional)?;
    let missing: Vec<&String> = required
        .iter()
        .filter(|n| !tracks.contains_key(*n))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "the bag has no joint states of {missing:?} (it has {seen:?}): name them in teaching.import.joint_map (bag name: URDF name)"
        ));
    }
    let names: Vec<String> = (required.iter().chain(optional))
        .filter(|n| tracks.contains_key(*n))
        .cloned()
        .collect();
    let (mut out_of_order, mut duplicates) = (0, 0);
    for track in tracks.values_mut() {
        out_of_order = out_of_order.max(track.windows(2).filter(|w| w[1].0 < w[0].0).count());
        track.sort_by_key(|s| s.0);
        let before = track.len();
        track.dedup_by_key(|s| s.0);
        duplicates = duplicates.max(before - track.len());
    }
    let start = names.iter().map(|n| tracks[n][0].0).max().unwrap_or(0);
    let end = (names.iter())
        .map(|n| tracks[n].last().map_or(0, |s| s.0))
        .min()
        .unwrap_or(0);
    let secs = |ns: i64| (ns - start) as f64 * 1e-9;
    let mut largest_gap = (0.0, String::new());
    for n in &names {
        for w in tracks[n].windows(2) {
            let gap = (w[1].0 - w[0].0) as f64 * 1e-9;
            if gap > max_gap && w[1].0 > start && w[0].0 < end {
                return Err(format!(
                    "no sample of joint {n:?} from {:.3} s to {:.3} s ({gap:.3} s, more than teaching.import.max_gap = {max_gap} s): a skill fitted across it would be a guess",
                    secs(w[0].0),
                    secs(w[1].0)
                ));
            }
            if gap > largest_gap.0 {
                largest_gap = (gap, n.clone());
            }
        }
    }
    let count = ((end - start).max(0) as f64 * 1e-9 * rate).floor() as usize + 1;
    let t: Vec<f64> = (0..count).map(|k| k as f64 / rate).collect();
    let columns: Vec<Vec<f64>> = names
        .iter()
        .map(|n| interpolate(&tracks[n], start, &t))
        .collect();
    let q = (0..count)
        .map(|k| columns.iter().map(|c| c[k]).collect())
        .collect();
    Ok(Series {
        names,
        t,
        q,
        t0_ns: start,
        out_of_order,
        duplicates,
        largest_gap,
    })
}

/// Each wanted joint's samples in message order, and every name the bag has.
fn tracks(
    states: &[BagJointState],
    joint_map: &BTreeMap<String, String>,
    required: &[String],
    optional: &[String],
) -> Result<(BTreeMap<String, Track>, Vec<String>), String> {
    let mut tracks: BTreeMap<String, Track> = BTreeMap::new();
    let mut seen: Vec<String> = Vec::new();
    for m in states {
        for (name, &q) in m.name.iter().zip(&m.position) {
            if !seen.contains(name) {
                seen.push(name.clone());
            }
            let urdf = joint_map.get(name).unwrap_or(name);
            if !(required.contains(urdf) || optional.contains(urdf)) {
                continue;
            }
            if !q.is_finite() {
                return Err(format!(
                    "joint {name:?} is {q} at stamp {}.{:09} s: the recording has NaN or infinite positions",
                    m.stamp_ns.div_euclid(1_000_000_000),
                    m.stamp_ns.rem_euclid(1_000_000_000)
                ));
            }
            tracks
                .entry(urdf.clone())
                .or_default()
                .push((m.stamp_ns, q));
        }
    }
    Ok((tracks, seen))
}

/// A sorted track linearly interpolated at times `t` (s after `start` ns), held at its ends.
/// Stamps are taken relative to `start` before they become floating point: nanoseconds since
/// the epoch are beyond an f64's integers.
fn interpolate(track: &Track, start: i64, t: &[f64]) -> Vec<f64> {
    let rel: Vec<(f64, f64)> = track
        .iter()
        .map(|&(ns, q)| ((ns - start) as f64 * 1e-9, q))
        .collect();
    let mut i = 0;
    t.iter()
        .map(|&at| {
            while i + 1 < rel.len() && rel[i + 1].0 < at {
                i += 1;
            }
            let (a, b) = (rel[i], rel[(i + 1).min(rel.len() - 1)]);
            if b.0 <= a.0 {
                return a.1;
            }
            let w = ((at - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            a.1 + w * (b.1 - a.1)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(ms: i64, names: &[&str], q: &[f64]) -> BagJointState {
        BagJointState {
            stamp_ns: 1_700_000_000_000_000_000 + ms * 1_000_000,
            name: names.iter().map(|s| s.to_string()).collect(),
            position: q.to_vec(),
        }
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn split_publishers_out_of_order_and_duplicates_resample_onto_one_grid() {
        // The arm at 100 Hz (one message late, one stamp twice), the finger at 50 Hz in messages
        // of its own, a joint the URDF does not know, and a rename.
        let mut states = Vec::new();
        for k in 0..=100 {
            states.push(msg(k * 10, &["a/j1", "other"], &[k as f64 * 0.01, 9.0]));
            if k % 2 == 0 {
                states.push(msg(k * 10, &["finger"], &[0.02 - k as f64 * 1e-4]));
            }
        }
        states.swap(10, 12);
        states.insert(30, states[30].clone());
        let map = BTreeMap::from([("a/j1".to_string(), "j1".to_string())]);
        let s = resample(
            &states,
            &map,
            &names(&["j1"]),
            &names(&["finger", "f2"]),
            200.0,
            0.1,
        )
        .unwrap();
        assert_eq!(s.names, names(&["j1", "finger"]));
        assert_eq!((s.out_of_order, s.duplicates), (1, 1));
        assert_eq!(s.t.len(), 201);
        for (k, q) in s.q.iter().enumerate() {
            let t = s.t[k];
            assert!((q[0] - t).abs() < 1e-9, "j1 at {t}: {}", q[0]);
            assert!((q[1] - (0.02 - t * 0.01)).abs() < 1e-9);
        }
        assert!((s.largest_gap.0 - 0.02).abs() < 1e-9 && s.largest_gap.1 == "finger");
    }

    #[test]
    fn a_missing_joint_a_gap_and_a_nan_are_refused_with_the_joint_named() {
        let states: Vec<_> = (0..50).map(|k| msg(k * 10, &["j1"], &[0.0])).collect();
        let e = resample(
            &states,
            &BTreeMap::new(),
            &names(&["j1", "j2"]),
            &[],
            100.0,
            0.25,
        )
        .unwrap_err();
        assert!(e.contains("\"j2\"") && e.contains("joint_map"), "{e}");
        let mut gappy = states.clone();
        gappy.drain(10..40);
        let e = resample(&gappy, &BTreeMap::new(), &names(&["j1"]), &[], 100.0, 0.25).unwrap_err();
        assert!(
            e.contains("from 0.090 s to 0.400 s") && e.contains("max_gap"),
            "{e}"
        );
        let mut nan = states;
        nan[5].position[0] = f64::NAN;
        let e = resample(&nan, &BTreeMap::new(), &names(&["j1"]), &[], 100.0, 0.25).unwrap_err();
        assert!(e.contains("NaN"), "{e}");
    }
}
