//! The run's tracking summary: per sub-task, how closely the arm followed its plan over the trials.

use crate::trial::TrialResult;
use serde::{Deserialize, Serialize};

/// One sub-task's tracking error over the trials that executed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// The sub-task.
    pub subtask: String,
    /// Trials that executed it.
    pub trials: usize,
    /// Median over those trials of each trial's largest joint error (rad or m).
    pub median_max_error: f64,
    /// The largest joint error of any trial.
    pub worst_max_error: f64,
    /// The arm joint it was on.
    pub worst_joint: String,
    /// The trial it was in.
    pub worst_trial: usize,
}

/// Per sub-task tracking over the trials, sub-tasks in the order they first appear.
pub(super) fn tracking_summary(trials: &[TrialResult]) -> Vec<TrackingSummary> {
    let mut order: Vec<&str> = Vec::new();
    for t in trials {
        for s in &t.tracking {
            if !order.contains(&s.subtask.as_str()) {
                order.push(&s.subtask);
            }
        }
    }
    order
        .into_iter()
        .map(|name| {
            let mut maxes: Vec<(f64, &str, usize)> = trials
                .iter()
                .flat_map(|t| {
                    t.tracking
                        .iter()
                        .filter(|s| s.subtask == name)
                        .map(move |s| (s.max_error, s.worst_joint.as_str(), t.index))
                })
                .collect();
            maxes.sort_by(|a, b| a.0.total_cmp(&b.0));
            let worst = maxes.last().copied().unwrap_or((0.0, "", 0));
            TrackingSummary {
                subtask: name.to_string(),
                trials: maxes.len(),
                median_max_error: maxes.get(maxes.len() / 2).map_or(0.0, |m| m.0),
                worst_max_error: worst.0,
                worst_joint: worst.1.to_string(),
                worst_trial: worst.2,
            }
        })
        .collect()
}
