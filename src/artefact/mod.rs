//! The artefacts a scenario's stages make and reuse: where each lives, its typed manifest, and
//! whether it is current for the inputs at hand. Stages ask this module; they never spell a
//! file name.
//!
//! | artefact | file | current when |
//! |---|---|---|
//! | demonstration | `<recordings>/<name>/demo.mcap` | its `simrig.scenario_hash` metadata is the scenario's |
//! | grasps | `<recordings>/<name>/grasps.json` | (written by `simrig teach` for the record, never read back) |
//! | skill | `<recordings>/<name>/skill.json` ([`SkillFile`]) | fitted to that demonstration and scenario |
//! | dataset | `<recordings>/<name>/dataset/` ([`DatasetManifest`]) | its `inputs_hash` is [`dataset_inputs_hash`] |
//! | model | `<recordings>/<name>/model/` ([`ModelInfo`]) | its `inputs_hash` is [`model_inputs_hash`] and it trained every epoch |
//! | evaluation | `<recordings>/<name>/eval.json`, `eval/<dataset>.json` on another dataset | (written by `simrig eval`, never reused) |
//! | run report | `<run folder>/report.json` | (a run's result, never reused) |

use crate::dmp::Skill;
use crate::math::sha256_hex;
use crate::pose::ModelInfo;
use crate::pose::infer::MODEL_JSON;
use crate::record::atomic::DirLock;
use crate::scenario::{DatasetFormat, Scenario, TrainingConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file name of a run's report inside its folder.
pub const REPORT_JSON: &str = "report.json";
/// The file name of a run's JUnit XML inside its folder.
pub const JUNIT_XML: &str = "junit.xml";
/// The file name of a run's summary for CI pages inside its folder.
pub const SUMMARY_MD: &str = "summary.md";
/// The file name of a run's rerun recording inside its folder.
pub const RUN_RRD: &str = "run.rrd";
/// The file name of a dataset's manifest inside its folder.
pub const DATASET_MANIFEST: &str = "manifest.json";

/// Where a scenario's artefacts live.
#[derive(Debug, Clone)]
pub struct Artefacts {
    root: PathBuf,
    dir: PathBuf,
    rendered: PathBuf,
    dataset: PathBuf,
    mix_in: Vec<PathBuf>,
    model: PathBuf,
    scenario_hash: String,
}

impl Artefacts {
    /// The artefacts of `scenario` under the recordings root (`<root>/<name>/`), with the
    /// scenario's `dataset.out`, `training.dataset` and `training.out` overrides.
    pub fn new(scenario: &Scenario, root: &Path) -> Self {
        let dir = scenario.recordings_dir(root);
        let f = &scenario.file;
        let rendered = f
            .dataset
            .as_ref()
            .and_then(|d| d.out.as_ref())
            .map(|d| scenario.resolve(d))
            .unwrap_or_else(|| dir.join("dataset"));
        let training = f.training.clone().unwrap_or_default();
        let dataset = training
            .dataset
            .map(|d| scenario.resolve(&d))
            .unwrap_or_else(|| rendered.clone());
        let mix_in = training
            .mix_in
            .iter()
            .map(|d| scenario.resolve(d))
            .collect();
        let model = training
            .out
            .map(|d| scenario.resolve(&d))
            .unwrap_or_else(|| dir.join("model"));
        Self {
            root: root.to_path_buf(),
            dir,
            rendered,
            dataset,
            mix_in,
            model,
            scenario_hash: scenario.hash.clone(),
        }
    }

    /// The recordings root.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// The scenario's recordings folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// The demonstration.
    pub fn demo(&self) -> PathBuf {
        self.dir.join("demo.mcap")
    }
    /// The demonstration's rerun recording.
    pub fn demo_rrd(&self) -> PathBuf {
        self.dir.join("demo.rrd")
    }
    /// The part's grasps as the cell uses them (`grasps.json`, written by teach).
    pub fn grasps(&self) -> PathBuf {
        self.dir.join("grasps.json")
    }
    /// The fitted skill.
    pub fn skill(&self) -> PathBuf {
        self.dir.join("skill.json")
    }
    /// The fit's rerun recording (demonstration against reproduction).
    pub fn fit_rrd(&self) -> PathBuf {
        self.dir.join("fit.rrd")
    }
    /// Where `simrig dataset` writes by default.
    pub fn rendered_dataset(&self) -> &Path {
        &self.rendered
    }
    /// The dataset the pose net trains on.
    pub fn dataset(&self) -> &Path {
        &self.dataset
    }
    /// The datasets mixed into the training images (`training.mix_in`).
    pub fn mix_in(&self) -> &[PathBuf] {
        &self.mix_in
    }
    /// The model folder.
    pub fn model(&self) -> &Path {
        &self.model
    }
    /// The evaluation of a model folder: `eval.json` beside it.
    pub fn eval_of(model_dir: &Path) -> PathBuf {
        model_dir.with_file_name("eval.json")
    }
    /// The evaluation of a model folder on another dataset: `eval/<dataset's folder name>.json`
    /// beside it, so that the held-out `eval.json` is kept.
    pub fn eval_on(model_dir: &Path, dataset_dir: &Path) -> PathBuf {
        let name = dataset_dir
            .file_name()
            .map_or_else(|| "dataset".into(), |n| n.to_string_lossy().into_owned());
        model_dir
            .with_file_name("eval")
            .join(format!("{name}.json"))
    }
    /// The lock held while the artefacts are checked and built.
    pub fn lock_path(&self) -> PathBuf {
        self.dir.join(".artefacts.lock")
    }
    /// Takes the lock (waiting for another process that holds it).
    pub fn lock(&self) -> std::io::Result<DirLock> {
        DirLock::acquire(&self.lock_path(), "this scenario's artefacts")
    }

    /// The demonstration's SHA-256 when it was taught from this version of the scenario.
    pub fn current_demo(&self) -> Option<String> {
        let demo = crate::record::read_demo(&self.demo()).ok()?;
        let made_from = demo.metadata.get("simrig")?.get("scenario_hash")?;
        (*made_from == self.scenario_hash).then_some(demo.hash)
    }

    /// Whether the skill was fitted to the demonstration with this hash and this scenario.
    pub fn skill_is_current(&self, demo_hash: &str) -> bool {
        SkillFile::read(&self.skill())
            .is_ok_and(|(s, _)| s.demo_hash == demo_hash && s.scenario_hash == self.scenario_hash)
    }

    /// Whether the training dataset was made from `inputs_hash`.
    pub fn dataset_freshness(&self, inputs_hash: &str) -> Freshness {
        match DatasetManifest::read(&self.dataset) {
            None => Freshness::Missing,
            Some(m) if m.inputs_hash == inputs_hash => Freshness::Current,
            Some(_) => Freshness::Stale,
        }
    }

    /// Whether the model was trained from `inputs_hash` for all `epochs`.
    pub fn model_freshness(&self, inputs_hash: &str, epochs: usize) -> Freshness {
        let info = crate::input::read_text_bounded(
            &self.model.join(MODEL_JSON),
            crate::input::cap::REPORT,
        )
        .ok()
        .and_then(|t| serde_json::from_str::<ModelInfo>(&t).ok());
        match info {
            None => Freshness::Missing,
            Some(m) if m.inputs_hash != inputs_hash => Freshness::Stale,
            Some(m) if m.epochs != epochs => Freshness::Interrupted,
            Some(_) => Freshness::Current,
        }
    }
}

/// Whether an artefact can be reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Freshness {
    /// Made from these inputs: reuse it.
    Current,
    /// Made from other inputs: rebuild it.
    Stale,
    /// Made from these inputs but not finished (a training that was stopped): resume it.
    Interrupted,
    /// Not there (or unreadable).
    Missing,
}

impl Freshness {
    /// `missing`, `stale`, … for the log.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Current => "current",
            Self::Stale => "stale",
            Self::Interrupted => "interrupted",
            Self::Missing => "missing",
        }
    }
}

/// `skill.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SkillFile {
    /// Format tag.
    pub format: String,
    /// simrig version that wrote it.
    pub simrig_version: String,
    /// SHA-256 of the demonstration it was fitted to.
    pub demo_hash: String,
    /// SHA-256 of the scenario file.
    pub scenario_hash: String,
    /// The gripper command at the end of each segment (`open` / `close`).
    pub gripper_after: Vec<String>,
    /// When within each segment (s from its first sample) the demonstration gave that command,
    /// if it changed within the segment: the trial gives it at the same moment of the phase.
    pub gripper_at_s: Vec<Option<f64>>,
    /// How long the demonstration took, first to last joint state (s).
    pub demo_duration_s: f64,
    /// The fitted skill.
    pub skill: Skill,
    /// Reproduction RMS error per joint (rad or m) over the whole demonstration, as
    /// `reproduction.rms`.
    pub reproduction_rms: Vec<f64>,
    /// How well the skill replays its demonstration, per sub-task and joint.
    pub reproduction: Reproduction,
}

/// The format tag of `skill.json` (2: DMPs with final velocity, sub-tasks sharing their
/// boundary sample; a file of another format is refitted).
pub const SKILL_FORMAT: &str = "simrig.skill/2";

/// The fitted skill replayed along the demonstrated goals, sampled at the demonstration's own
/// times from each sub-task's first sample (the fit's time origin), each sub-task starting
/// where the replay of the previous one ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reproduction {
    /// RMS error per joint over the whole demonstration (each sample once).
    pub rms: Vec<f64>,
    /// Each joint's range over the whole demonstration.
    pub joint_ranges: Vec<f64>,
    /// Per sub-task.
    pub subtasks: Vec<SubtaskReproduction>,
}

/// One sub-task's reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubtaskReproduction {
    /// The sub-task.
    pub name: String,
    /// Its demonstrated duration τ (s).
    pub duration_s: f64,
    /// RMS error per joint over its samples.
    pub rms: Vec<f64>,
    /// Distance to its goal at τ per joint.
    pub goal_error: Vec<f64>,
}

/// Why `skill.json` cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SkillFileError {
    /// It cannot be read.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// It is not a skill file.
    #[error("{}: {cause}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        cause: serde_json::Error,
    },
    /// It is a skill file of another format (refit it).
    #[error("{}: format {found:?}, expected {SKILL_FORMAT:?}: run `simrig fit` again", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format tag.
        found: String,
    },
}

impl SkillFile {
    /// Reads `skill.json`; also returns its text (the report records its hash).
    pub fn read(path: &Path) -> Result<(Self, String), SkillFileError> {
        let text =
            crate::input::read_text_bounded(path, crate::input::cap::REPORT).map_err(|cause| {
                SkillFileError::Io {
                    path: path.to_path_buf(),
                    cause,
                }
            })?;
        let skill: Self = serde_json::from_str(&text).map_err(|cause| SkillFileError::Parse {
            path: path.to_path_buf(),
            cause,
        })?;
        if skill.format != SKILL_FORMAT {
            return Err(SkillFileError::Format {
                path: path.to_path_buf(),
                found: skill.format,
            });
        }
        Ok((skill, text))
    }
}

/// A dataset's `manifest.json` (keys in alphabetical order, as written since the first format).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetManifest {
    /// The adapter that rendered it.
    pub adapter: String,
    /// The background setting (`table`, `plain`, …).
    pub background: String,
    /// How many background images were composited behind the part.
    pub background_images: usize,
    /// The lens blur range (px).
    pub blur_px: [f64; 2],
    /// `clean-pvnet custom` or `bop`.
    pub format: String,
    /// Number of images.
    pub images: usize,
    /// [`dataset_inputs_hash`] of what made it.
    pub inputs_hash: String,
    /// The camera model.
    pub intrinsics: ManifestIntrinsics,
    /// The JPEG encoder.
    pub jpeg_encoder: String,
    /// What the pose files hold.
    pub pose: String,
    /// Whether materials, lights and noise were randomised.
    pub randomize: bool,
    /// The viewpoint sampler.
    pub sampler: ManifestSampler,
    /// The scenario's name.
    pub scenario: String,
    /// SHA-256 of the scenario file.
    pub scenario_hash: String,
    /// The seed.
    pub seed: u64,
    /// simrig's version.
    pub simrig_version: String,
    /// The part's symmetry.
    pub symmetry: String,
}

/// The camera model of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct ManifestIntrinsics {
    pub cx: f64,
    pub cy: f64,
    pub fx: f64,
    pub fy: f64,
    pub height: u32,
    pub width: u32,
}

/// The viewpoint sampler of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestSampler {
    /// Elevation range (rad).
    pub elevation: [f64; 2],
    /// Largest camera roll (rad).
    pub max_roll: f64,
    /// The sampling mode.
    pub mode: String,
    /// Distance range (m).
    pub radius: [f64; 2],
}

impl DatasetManifest {
    /// Reads a dataset folder's manifest (None: missing or not a simrig manifest).
    pub fn read(dir: &Path) -> Option<Self> {
        crate::input::read_text_bounded(&dir.join(DATASET_MANIFEST), crate::input::cap::REPORT)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
    }

    /// Writes it into a dataset folder.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let bytes = serde_json::to_vec_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(DATASET_MANIFEST), bytes)
    }
}

/// SHA-256 of a dataset's `manifest.json` ("" when it has none: a dataset made elsewhere).
pub fn manifest_sha(dir: &Path) -> String {
    std::fs::read(dir.join(DATASET_MANIFEST))
        .map(|b| sha256_hex(&b))
        .unwrap_or_default()
}

/// What a dataset's content hashes to: every image, mask and pose and its camera and model
/// (not its manifest, which a copy with edited labels keeps); empty when the folder is not a
/// dataset.
pub fn dataset_content_sha(dir: &Path) -> String {
    let Ok(n) = crate::dataset::pvnet::sample_count(dir) else {
        return String::new();
    };
    let mut bytes = Vec::new();
    for name in ["camera.txt", "model.ply"] {
        bytes.extend(std::fs::read(dir.join(name)).unwrap_or_default());
    }
    for i in 0..n {
        let (rgb, mask, pose) = crate::dataset::pvnet::sample_paths(dir, i);
        for p in [rgb, mask, pose] {
            bytes.extend(sha256_hex(&std::fs::read(p).unwrap_or_default()).into_bytes());
        }
    }
    sha256_hex(&bytes)
}

/// The renderer's revision, in the dataset's hash: a dataset drawn by an older renderer is
/// stale (2: the key light's shadow and the part's contact shadow; 3: the floor mirrored in
/// the metal, a sky, soft shadows, tone curves, and the randomisation over them; 4: the lens
/// blur in linear light).
pub const RENDERER_REVISION: u32 = 4;

/// The hash of what a dataset is made from: the dataset and camera sections, the part files,
/// the seed and the simrig version (`simrig run` re-renders when it changes).
pub fn dataset_inputs_hash(scenario: &Scenario, images: usize, format: DatasetFormat) -> String {
    let f = &scenario.file;
    let part_yaml = scenario.resolve(&f.part.model);
    let part_bytes = std::fs::read(&part_yaml).unwrap_or_default();
    let mesh_bytes = crate::assets::PartModel::load(&part_yaml)
        .ok()
        .and_then(|p| std::fs::read(&p.mesh_path).ok())
        .unwrap_or_default();
    // The dataset is rendered by the pinhole camera: the lens's distortion is taken out of the
    // cell camera's image before the net, so it does not make the dataset stale.
    let camera = f.camera.clone().map(|mut c| {
        c.distortion = None;
        c
    });
    let v = serde_json::json!({
        "dataset": f.dataset, "camera": camera, "renderer": RENDERER_REVISION, "seed": f.seed, "images": images, "format": format!("{format:?}"), "version": crate::VERSION,
        "part_yaml": sha256_hex(&part_bytes), "part_mesh": sha256_hex(&mesh_bytes),
    });
    sha256_hex(v.to_string().as_bytes())
}

/// The hash of what a model is made from: the dataset manifest, the training settings and, for
/// an n-fold symmetric part, that its keypoints are labelled as a turned part's
/// ([`crate::pose::model::TurnedLabels`]; its models from before, labelled with the dataset's
/// poses, are stale; other parts' hashes are unchanged).
pub fn model_inputs_hash(
    dataset_manifest_sha: &str,
    mix_in_shas: &[String],
    cfg: &TrainingConfig,
    seed: u64,
    turned: Option<crate::pose::model::TurnedLabels>,
) -> String {
    let mut settings = serde_json::json!({ "dataset": dataset_manifest_sha, "training": { "input_size": cfg.input_size, "epochs": cfg.epochs, "batch": cfg.batch, "lr": cfg.learning_rate.get(), "val_fraction": cfg.val_fraction.get(), "base_channels": cfg.base_channels, "keypoints": cfg.keypoints }, "seed": seed, "trainer": crate::pose::train::TRAINER_REVISION });
    // Only when there are any: a model trained without them keeps its hash.
    if !mix_in_shas.is_empty() {
        settings["mix_in"] = serde_json::json!(mix_in_shas);
    }
    if let Some(t) = turned {
        settings["labels"] = serde_json::json!({ "turned_about": t.axis, "order": t.order });
    }
    sha256_hex(settings.to_string().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default scenario copied into `dir`, with `training:` starting with `training`.
    fn scenario(dir: &Path, training: &str) -> Scenario {
        let path = dir.join("s.yaml");
        let base = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/brass_bushing.yaml"),
        )
        .expect("default scenario");
        // Relative paths of the default scenario resolve from its own folder.
        let text = base
            .replace("../sim/", &format!("{}/sim/", env!("CARGO_MANIFEST_DIR")))
            .replace("training:\n", &format!("training:\n{training}"));
        std::fs::write(&path, text).expect("write");
        Scenario::load(&path).expect("scenario")
    }

    #[test]
    fn paths_follow_the_scenario_overrides() {
        let dir = tempfile::tempdir().expect("tempdir");
        let s = scenario(dir.path(), "");
        let a = Artefacts::new(&s, Path::new("rec"));
        assert_eq!(a.skill(), Path::new("rec/brass_bushing/skill.json"));
        assert_eq!(a.dataset(), Path::new("rec/brass_bushing/dataset"));
        assert_eq!(a.dataset(), a.rendered_dataset());
        assert_eq!(a.model(), Path::new("rec/brass_bushing/model"));
        assert_eq!(
            Artefacts::eval_of(a.model()),
            Path::new("rec/brass_bushing/eval.json")
        );
        let s = scenario(
            dir.path(),
            "  dataset: elsewhere/ds\n  out: elsewhere/net\n",
        );
        let a = Artefacts::new(&s, Path::new("rec"));
        assert_eq!(a.dataset(), dir.path().join("elsewhere/ds"));
        assert_eq!(a.rendered_dataset(), Path::new("rec/brass_bushing/dataset"));
        assert_eq!(a.model(), dir.path().join("elsewhere/net"));
    }

    #[test]
    fn a_dataset_is_current_only_for_the_inputs_that_made_it() {
        let dir = tempfile::tempdir().expect("tempdir");
        let s = scenario(dir.path(), "");
        let a = Artefacts::new(&s, dir.path());
        let want = dataset_inputs_hash(&s, 10, DatasetFormat::Pvnet);
        assert_eq!(a.dataset_freshness(&want), Freshness::Missing);
        std::fs::create_dir_all(a.dataset()).expect("folder");
        let m = DatasetManifest {
            adapter: "test".into(),
            background: "table".into(),
            background_images: 0,
            blur_px: [0.0, 0.0],
            format: "clean-pvnet custom".into(),
            images: 10,
            inputs_hash: want.clone(),
            intrinsics: ManifestIntrinsics {
                cx: 1.0,
                cy: 1.0,
                fx: 1.0,
                fy: 1.0,
                height: 2,
                width: 2,
            },
            jpeg_encoder: "test".into(),
            pose: "camera_from_part".into(),
            randomize: true,
            sampler: ManifestSampler {
                elevation: [0.2, 1.4],
                max_roll: 0.5,
                mode: "part_sphere".into(),
                radius: [0.1, 0.3],
            },
            scenario: s.file.name.clone(),
            scenario_hash: s.hash.clone(),
            seed: 7,
            simrig_version: crate::VERSION.into(),
            symmetry: "None".into(),
        };
        m.write(a.dataset()).expect("write");
        assert_eq!(DatasetManifest::read(a.dataset()), Some(m));
        assert_eq!(a.dataset_freshness(&want), Freshness::Current);
        let other = dataset_inputs_hash(&s, 11, DatasetFormat::Pvnet);
        assert_eq!(a.dataset_freshness(&other), Freshness::Stale);
        // The model hash follows the manifest's bytes.
        let tc = TrainingConfig::default();
        let h = model_inputs_hash(&manifest_sha(a.dataset()), &[], &tc, 7, None);
        assert_ne!(h, model_inputs_hash("", &[], &tc, 7, None));
        // Images mixed into the training make another model.
        let mixed = model_inputs_hash(&manifest_sha(a.dataset()), &["ab".into()], &tc, 7, None);
        assert_ne!(h, mixed);
        let six = crate::pose::model::TurnedLabels {
            axis: [0.0, 0.0, 1.0],
            order: 6,
        };
        assert_ne!(
            h,
            model_inputs_hash(&manifest_sha(a.dataset()), &[], &tc, 7, Some(six))
        );
        assert_eq!(a.model_freshness(&h, tc.epochs), Freshness::Missing);
    }
}
