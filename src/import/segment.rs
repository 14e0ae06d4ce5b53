//! Cutting a demonstration without markers into the task's sub-tasks: where the gripper closes
//! or opens (from the finger joints), and where the tool pauses (its speed below a threshold for
//! a minimum time). The task says how many sub-tasks there are and at which of them the gripper
//! acts; the sub-task that closes the gripper ends when the tool moves on after the fingers have
//! closed, and the others end at the stillest moment of the longest pauses between those.

use crate::scenario::GripperAction;

/// Finger motion that counts as a gripper event: the fingers move at least this share of their
/// stroke (open to closed) ...
const EVENT_STROKE: f64 = 0.1;
/// ... moving faster than this share of their stroke per second.
const EVENT_RATE: f64 = 0.2;
/// Half-width of the central differences of finger and tool motion (s): 50 ms averages the
/// recording's noise without blurring a pause.
const HALF_WINDOW: f64 = 0.05;
/// A pause this soon after the fingers stop still belongs to their event (s).
const EVENT_PAUSE_SLACK: f64 = 0.5;

/// The fingers closing or opening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperEvent {
    /// When the fingers started to move (s).
    pub start: f64,
    /// When they stopped (s).
    pub end: f64,
    /// Which way.
    pub action: GripperAction,
}

/// The tool still for a while.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pause {
    /// First still sample's time (s).
    pub start: f64,
    /// Last still sample's time (s).
    pub end: f64,
    /// The stillest moment (s).
    pub stillest: f64,
}

/// Central-difference rates of `x` over ±[`HALF_WINDOW`] (one-sided at the ends).
pub fn rates(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = t.len();
    let dt = match n {
        0 | 1 => return vec![0.0; n],
        _ => (t[n - 1] - t[0]) / (n - 1) as f64,
    };
    let m = ((HALF_WINDOW / dt).round() as usize).max(1);
    (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(m), (k + m).min(n - 1));
            if b > a {
                (x[b] - x[a]) / (t[b] - t[a])
            } else {
                0.0
            }
        })
        .collect()
}

/// The gripper's events from how far closed it is (0 open, 1 closed) at times `t`: spans where
/// it moves faster than [`EVENT_RATE`] by at least [`EVENT_STROKE`], alternating from open
/// (a second close while closed is the same grip tightening).
pub fn gripper_events(t: &[f64], closed: &[f64]) -> Vec<GripperEvent> {
    let rate = rates(t, closed);
    let mut spans: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    while k < t.len() {
        if rate[k].abs() <= EVENT_RATE {
            k += 1;
            continue;
        }
        let sign = rate[k].signum();
        let a = k;
        while k < t.len() && rate[k] * sign > EVENT_RATE {
            k += 1;
        }
        spans.push((a, k - 1));
    }
    let mut events: Vec<GripperEvent> = Vec::new();
    let mut is_closed = false;
    for (a, b) in spans {
        let moved = closed[b] - closed[a];
        if moved.abs() < EVENT_STROKE || (moved > 0.0) == is_closed {
            continue;
        }
        is_closed = moved > 0.0;
        events.push(GripperEvent {
            start: t[a],
            end: t[b],
            action: if is_closed {
                GripperAction::Close
            } else {
                GripperAction::Open
            },
        });
    }
    events
}

/// The spans where `speed` stays below `max_speed` for at least `min_time`.
pub fn pauses(t: &[f64], speed: &[f64], max_speed: f64, min_time: f64) -> Vec<Pause> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < t.len() {
        if speed[k] >= max_speed {
            k += 1;
            continue;
        }
        let a = k;
        while k < t.len() && speed[k] < max_speed {
            k += 1;
        }
        let b = k - 1;
        if t[b] - t[a] >= min_time {
            let still = (a..=b)
                .min_by(|&i, &j| speed[i].total_cmp(&speed[j]))
                .unwrap_or(a);
            out.push(Pause {
                start: t[a],
                end: t[b],
                stillest: t[still],
            });
        }
    }
    out
}

/// The sub-tasks' spans, one per waypoint of the task (`actions`: each waypoint's gripper
/// press), over a demonstration from `t_first` to `t_last` with these events and pauses.
pub fn segment(
    t_first: f64,
    t_last: f64,
    actions: &[Option<GripperAction>],
    events: &[GripperEvent],
    pauses: &[Pause],
) -> Result<Vec<(f64, f64)>, String> {
    let pressed: Vec<(usize, GripperAction)> = (actions.iter().enumerate())
        .filter_map(|(i, a)| a.map(|a| (i, a)))
        .collect();
    let seen: Vec<GripperAction> = events.iter().map(|e| e.action).collect();
    let want: Vec<GripperAction> = pressed.iter().map(|p| p.1).collect();
    if seen != want {
        return Err(format!(
            "the fingers {} in the bag, the task {} (teaching.waypoints' gripper presses): record the finger joints on the joint-state topic, or publish sub-task markers (teaching.import.marker_topic)",
            describe(&seen, "never move"),
            describe(&want, "never presses the gripper")
        ));
    }
    // The demonstration starts when the tool first moves and ends when it last stops, unless
    // the gripper acts while it rests.
    let first_event = events.first().map_or(f64::INFINITY, |e| e.start);
    let last_event = events.last().map_or(f64::NEG_INFINITY, |e| e.end);
    let start = match pauses.first() {
        Some(p) if p.start <= t_first + 1e-9 && p.end < first_event => p.end,
        _ => t_first,
    };
    let end = match pauses.last() {
        Some(p) if p.end >= t_last - 1e-9 && p.start > last_event => p.start,
        _ => t_last,
    };
    // Anchors: the boundary after each pressing waypoint, where the tool moves on after the
    // fingers have acted.
    let mut bounds: Vec<Option<f64>> = vec![None; actions.len() + 1];
    bounds[0] = Some(start);
    bounds[actions.len()] = Some(end);
    let mut used: Vec<Pause> = Vec::new();
    for (&(i, _), e) in pressed.iter().zip(events) {
        let pause =
            (pauses.iter()).find(|p| p.end >= e.start && p.start <= e.end + EVENT_PAUSE_SLACK);
        used.extend(pause);
        let after = pause.map_or(e.end, |p| p.end.max(e.end));
        bounds[i + 1] = Some(bounds[i + 1].map_or(after, |b: f64| b.max(after)).min(end));
    }
    fill_between_anchors(&mut bounds, pauses, &used)?;
    let b: Vec<f64> = bounds.into_iter().map(|b| b.unwrap_or(end)).collect();
    Ok(b.windows(2).map(|w| (w[0], w[1])).collect())
}

/// Between two known boundaries, the unknown ones at the stillest moments of the longest
/// pauses strictly between them (other than the gripper events' own).
fn fill_between_anchors(
    bounds: &mut [Option<f64>],
    pauses: &[Pause],
    used: &[Pause],
) -> Result<(), String> {
    let mut lo = 0;
    while lo + 1 < bounds.len() {
        let hi = (lo + 1..bounds.len())
            .find(|&i| bounds[i].is_some())
            .unwrap_or(bounds.len() - 1);
        let need = hi - lo - 1;
        let (a, b) = (
            bounds[lo].unwrap_or(0.0),
            bounds[hi].unwrap_or(f64::INFINITY),
        );
        let mut candidates: Vec<&Pause> = (pauses.iter())
            .filter(|p| p.stillest > a + 1e-9 && p.end < b - 1e-9 && !used.contains(p))
            .collect();
        if candidates.len() < need {
            return Err(format!(
                "between {a:.2} s and {b:.2} s the task has {} sub-tasks but the tool pauses there only {} time(s): pause at each waypoint when demonstrating (below teaching.import.pause_speed for teaching.import.pause_time), or publish sub-task markers (teaching.import.marker_topic)",
                need + 1,
                candidates.len()
            ));
        }
        candidates.sort_by(|p, q| (q.end - q.start).total_cmp(&(p.end - p.start)));
        let mut chosen: Vec<f64> = candidates[..need].iter().map(|p| p.stillest).collect();
        chosen.sort_by(f64::total_cmp);
        for (k, c) in chosen.into_iter().enumerate() {
            bounds[lo + 1 + k] = Some(c);
        }
        lo = hi;
    }
    Ok(())
}

fn describe(actions: &[GripperAction], none: &str) -> String {
    if actions.is_empty() {
        return none.into();
    }
    let words: Vec<&str> = (actions.iter())
        .map(|a| match a {
            GripperAction::Close => "close",
            GripperAction::Open => "open",
        })
        .collect();
    words.join(", then ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use GripperAction::{Close, Open};

    /// A tool that moves at 0.1 m/s except in the given still spans; 100 Hz.
    fn speed_with_pauses(still: &[(f64, f64)], end: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=(end * 100.0) as usize)
            .map(|k| k as f64 * 0.01)
            .collect();
        let v = (t.iter())
            .map(|&s| match still.iter().find(|&&(a, b)| s >= a && s <= b) {
                Some((a, b)) => 0.001 + 0.001 * (s - 0.5 * (a + b)).abs(),
                None => 0.1,
            })
            .collect();
        (t, v)
    }

    #[test]
    fn a_pick_and_place_is_cut_at_its_gripper_events_and_pauses() {
        // Rest, approach, grasp (fingers close 3.0–3.4 in a pause), lift, transfer, place (open
        // at 8.0–8.3), retreat, rest.
        let still = [
            (0.0, 0.5),
            (1.9, 2.1),
            (2.9, 3.6),
            (4.4, 4.7),
            (6.4, 6.7),
            (7.9, 8.5),
            (9.5, 10.0),
        ];
        let (t, v) = speed_with_pauses(&still, 10.0);
        let closed: Vec<f64> = (t.iter())
            .map(|&s| {
                let c = ((s - 3.0) / 0.4).clamp(0.0, 1.0) * 0.6;
                if s < 8.0 {
                    c
                } else {
                    0.6 * (1.0 - ((s - 8.0) / 0.3).clamp(0.0, 1.0))
                }
            })
            .collect();
        let events = gripper_events(&t, &closed);
        assert_eq!(events.len(), 2, "{events:?}");
        assert_eq!((events[0].action, events[1].action), (Close, Open));
        assert!((events[0].start - 3.0).abs() < 0.06 && (events[1].start - 8.0).abs() < 0.06);
        let p = pauses(&t, &v, 0.01, 0.1);
        assert_eq!(p.len(), 7);
        let actions = [None, Some(Close), None, None, Some(Open), None];
        let spans = segment(t[0], *t.last().unwrap(), &actions, &events, &p).unwrap();
        let ends: Vec<f64> = spans.iter().map(|s| s.1).collect();
        let want = [2.0, 3.6, 4.55, 6.55, 8.5, 9.5];
        for (e, w) in ends.iter().zip(want) {
            assert!((e - w).abs() < 0.051, "{ends:?}");
        }
        assert!((spans[0].0 - 0.5).abs() < 1e-9);
        // One pause too few between the grasp and the release.
        let fewer: Vec<Pause> = p
            .iter()
            .copied()
            .filter(|q| (q.start - 4.4).abs() > 0.01)
            .collect();
        let e = segment(t[0], *t.last().unwrap(), &actions, &events, &fewer).unwrap_err();
        assert!(
            e.contains("3 sub-tasks but the tool pauses there only 1 time(s)"),
            "{e}"
        );
        // A bag whose fingers never move, for a task that grasps.
        let e = segment(t[0], 10.0, &actions, &[], &p).unwrap_err();
        assert!(
            e.contains("never move") && e.contains("close, then open"),
            "{e}"
        );
    }
}
