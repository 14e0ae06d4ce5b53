//! Dataset throughput at 640x480 (rgb jpg + mask png + pose npy per image) against pyrender
//! (PyPI, offscreen EGL) rendering the same mesh at the same resolution and intrinsics and
//! writing the same files, in the same run.
//!
//! `cargo bench --bench render`.

#[path = "peer.rs"]
mod peer;

use simrig::scenario::Scenario;
use simrig::stages::{DatasetOptions, dataset};

fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut scenario = Scenario::load(root.join("scenarios/brass_bushing.yaml"))?;
    // The peer renders the part on a plain background: compare like with like (the default
    // scenario's own dataset uses the textured table).
    // and no camera blur (the peer draws none).
    if let Some(d) = scenario.file.dataset.as_mut() {
        d.background = simrig::scenario::DatasetBackground::White;
        d.blur_px = [simrig::scenario::units::NonNegative::new(0.0).expect("0 is non-negative"); 2];
    }
    let tmp = tempfile::tempdir()?;
    let n = 500;
    let mesh = root
        .join("sim/parts/brass_bushing/bushing.stl")
        .to_string_lossy()
        .into_owned();
    // Two rates per tool: the whole run (start-up included: device, shaders, environment
    // pre-filtering for simrig; EGL context and mesh upload for pyrender) and the steady
    // render-and-write loop alone. The tools take turns, and each pair gives a ratio: the
    // machine's speed drifts between runs, far less within a pair.
    let (mut ours, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut adapter = String::new();
    for _ in 0..3 {
        let opts = DatasetOptions {
            images: Some(n),
            format: None,
            out: Some(tmp.path().join("ds")),
            recordings_root: tmp.path().to_path_buf(),
            progress: false,
            interrupt: None,
        };
        let out = dataset(&scenario, &opts)?;
        adapter = format!(
            "{}, JPEG by {}",
            out.adapter,
            simrig::dataset::jpeg::encoder_name()
        );
        let (total, steady) = (
            n as f64 / out.seconds,
            n as f64 / (out.seconds - out.setup_seconds),
        );
        let kv = match peer::run_peer("pyrender_dataset.py", &[mesh.clone(), n.to_string()]) {
            Ok(kv) => kv,
            Err(e) => {
                println!(
                    "simrig dataset ({n} images 640x480, {adapter}): {total:.1} images/s with start-up, {steady:.1} steady; pyrender peer unavailable: {e}"
                );
                return Ok(());
            }
        };
        let (pt, ps) = (
            kv.get("images_per_s_with_setup")
                .copied()
                .unwrap_or(f64::NAN),
            kv.get("images_per_s").copied().unwrap_or(f64::NAN),
        );
        println!(
            "  pair: simrig {total:.1} / {steady:.1} images/s, pyrender {pt:.1} / {ps:.1} (with start-up / steady)"
        );
        ours.push((total, steady));
        theirs.push((pt, ps));
        ratios.push((total / pt, steady / ps));
    }
    let med = |v: &[(f64, f64)], second: bool| {
        peer::median(v.iter().map(|p| if second { p.1 } else { p.0 }).collect())
    };
    println!(
        "simrig dataset ({n} images 640x480, {adapter}): {:.1} images/s with start-up ({n} images in {:.1} s), {:.1} images/s steady",
        med(&ours, false),
        n as f64 / med(&ours, false),
        med(&ours, true)
    );
    println!(
        "pyrender (EGL, llvmpipe): {:.1} images/s with start-up, {:.1} steady",
        med(&theirs, false),
        med(&theirs, true)
    );
    println!(
        "simrig / pyrender (median of the pairs' ratios) = {:.2}x with start-up, {:.2}x steady",
        med(&ratios, false),
        med(&ratios, true)
    );
    Ok(())
}
