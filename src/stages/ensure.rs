//! Building what a run needs: each artefact is checked by [`crate::artefact`] and rebuilt by
//! its stage when it is missing or stale, under the scenario's artefact lock (shards started at
//! once on a fresh volume: one builds, the others wait and reuse).

use super::error::StageError;
use crate::artefact::{Artefacts, Freshness, dataset_inputs_hash, manifest_sha};
use crate::record::atomic::DirLock;
use crate::scenario::{DatasetFormat, Perception, Scenario};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Makes the artefacts the run needs when they are missing or stale; returns what was built.
pub fn ensure_artefacts(
    scenario: &Scenario,
    root: &Path,
    perception: Perception,
    progress: bool,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<Vec<String>, StageError> {
    let artefacts = Artefacts::new(scenario, root);
    let _lock = artefact_lock(&artefacts)?;
    let mut built = ensure_skill(scenario, &artefacts, progress, interrupt.clone())?;
    if perception == Perception::Oracle {
        return Ok(built);
    }
    if ensure_dataset(scenario, &artefacts, progress, interrupt.clone())? {
        built.push("dataset".into());
    }
    if ensure_model(scenario, &artefacts, progress, interrupt)? {
        built.push("model".into());
    }
    Ok(built)
}

/// Teaches when the demonstration is missing or was taught from another version of the
/// scenario, and fits the skill when it was not fitted to that demonstration.
fn ensure_skill(
    scenario: &Scenario,
    artefacts: &Artefacts,
    progress: bool,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<Vec<String>, StageError> {
    let mut built = Vec::new();
    let root = artefacts.root();
    let demo_hash = match artefacts.current_demo() {
        Some(h) => h,
        None => {
            let demo = artefacts.demo();
            match super::replay::imported_from(&demo) {
                Some(source) => reimport(scenario, artefacts, source, interrupt)?,
                None => {
                    tracing::info!(
                        "{}: teaching (demonstration missing or made from another scenario version)",
                        demo.display()
                    );
                    let opts = super::TeachOptions {
                        recordings_root: root.to_path_buf(),
                        write_rrd: true,
                        progress,
                        interrupt,
                    };
                    super::teach(scenario, &opts)?;
                }
            }
            built.push("demo".into());
            let bytes = std::fs::read(&demo).map_err(|cause| StageError::Io {
                path: demo.clone(),
                cause,
            })?;
            crate::math::sha256_hex(&bytes)
        }
    };
    if !artefacts.skill_is_current(&demo_hash) {
        tracing::info!(
            "{}: fitting the skill (missing or stale)",
            artefacts.skill().display()
        );
        let opts = super::FitOptions {
            recordings_root: root.to_path_buf(),
            write_rrd: true,
        };
        super::fit(scenario, &opts)?;
        built.push("skill".into());
    }
    Ok(built)
}

/// A demonstration imported from a bag, made for another version of the scenario: the same
/// bag imported again the same way (a scripted demonstration would replace the user's).
fn reimport(
    scenario: &Scenario,
    artefacts: &Artefacts,
    (bag, replay): (std::path::PathBuf, bool),
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<(), StageError> {
    let demo = artefacts.demo();
    if !bag.exists() {
        return Err(StageError::Input(format!(
            "{} was imported from {}, which is gone, for another version of the scenario: import a bag again (simrig fit --demo BAG or simrig teach --replay BAG), or delete demo.mcap to teach with the scripted human",
            demo.display(),
            bag.display()
        )));
    }
    tracing::info!(
        "{}: importing {} again (the scenario changed)",
        demo.display(),
        bag.display()
    );
    let opts = super::ImportOptions {
        recordings_root: artefacts.root().to_path_buf(),
        bag,
        replay,
        interrupt,
    };
    super::import_demo(scenario, &opts)?;
    Ok(())
}

/// Renders the dataset when it is missing or was made from other inputs; true when it did.
fn ensure_dataset(
    scenario: &Scenario,
    artefacts: &Artefacts,
    progress: bool,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<bool, StageError> {
    let cfg = scenario.file.dataset.clone().ok_or_else(|| {
        StageError::from(scenario.invalid(
            "dataset",
            "missing: the pvnet perception needs a dataset section (or run with --perception oracle)",
        ))
    })?;
    let freshness =
        artefacts.dataset_freshness(&dataset_inputs_hash(scenario, cfg.images, cfg.format));
    if freshness == Freshness::Current {
        return Ok(false);
    }
    if cfg.format != DatasetFormat::Pvnet {
        return Err(StageError::from(scenario.invalid(
            "dataset.format",
            "the pose net trains on the pvnet layout: set `format: pvnet`",
        )));
    }
    let ds_dir = artefacts.dataset().to_path_buf();
    tracing::info!(
        "{}: rendering the dataset ({})",
        ds_dir.display(),
        freshness.as_str()
    );
    let opts = super::DatasetOptions {
        images: None,
        out: Some(ds_dir),
        format: None,
        recordings_root: artefacts.root().to_path_buf(),
        progress,
        interrupt,
    };
    super::dataset(scenario, &opts)?;
    Ok(true)
}

/// Trains the pose net when it is missing, stale or was interrupted; true when it did.
fn ensure_model(
    scenario: &Scenario,
    artefacts: &Artefacts,
    progress: bool,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<bool, StageError> {
    let tc = super::training_config(scenario);
    let mixed_in = super::train::refs_of(artefacts.mix_in());
    let want =
        super::train::model_hash(scenario, &tc, &manifest_sha(artefacts.dataset()), &mixed_in)?;
    let freshness = artefacts.model_freshness(&want, tc.epochs);
    if freshness == Freshness::Current {
        return Ok(false);
    }
    let resume = freshness == Freshness::Interrupted;
    tracing::info!(
        "{}: training the pose net ({}; {} epochs)",
        artefacts.model().display(),
        if resume {
            "resuming an interrupted training"
        } else {
            freshness.as_str()
        },
        tc.epochs
    );
    let opts = super::TrainOptions {
        recordings_root: artefacts.root().to_path_buf(),
        dataset: Some(artefacts.dataset().to_path_buf()),
        out: Some(artefacts.model().to_path_buf()),
        write_rrd: true,
        progress,
        interrupt,
        resume,
        ..Default::default()
    };
    super::train(scenario, &opts)?;
    Ok(true)
}

/// The lock every process takes before it checks or builds a scenario's artefacts (demo,
/// skill, dataset, model).
pub fn artefact_lock(artefacts: &Artefacts) -> Result<DirLock, StageError> {
    artefacts.lock().map_err(|cause| StageError::Io {
        path: artefacts.lock_path(),
        cause,
    })
}
