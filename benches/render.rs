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
    if let Some(d) = scenario.file.dataset.as_mut() {
        d.background = simrig::scenario::DatasetBackground::White;
    }
    let tmp = tempfile::tempdir()?;
    let n = 500;
    // Two rates per tool: the whole run (start-up included: device, shaders, environment
    // pre-filtering for simrig; EGL context and mesh upload for pyrender) and the steady
    // render-and-write loop alone.
    let (mut total, mut steady) = (Vec::new(), Vec::new());
    let mut adapter = String::new();
    for _ in 0..3 {
        let opts = DatasetOptions { images: Some(n), format: None, out: Some(tmp.path().join("ds")), recordings_root: tmp.path().to_path_buf(), progress: false, interrupt: None };
        let out = dataset(&scenario, &opts)?;
        adapter = out.adapter.clone();
        total.push(n as f64 / out.seconds);
        steady.push(n as f64 / (out.seconds - out.setup_seconds));
    }
    let (simrig_total, simrig_steady) = (peer::median(total), peer::median(steady));
    println!("simrig dataset ({n} images 640x480, {adapter}): {simrig_total:.1} images/s with start-up ({n} images in {:.1} s), {simrig_steady:.1} images/s steady", n as f64 / simrig_total);
    let mesh = root.join("sim/parts/brass_bushing/bushing.stl").to_string_lossy().into_owned();
    let (mut peer_total, mut peer_steady) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        match peer::run_peer("pyrender_dataset.py", &[mesh.clone(), n.to_string()]) {
            Ok(kv) => {
                peer_total.push(kv.get("images_per_s_with_setup").copied().unwrap_or(f64::NAN));
                peer_steady.push(kv.get("images_per_s").copied().unwrap_or(f64::NAN));
            }
            Err(e) => {
                println!("pyrender peer unavailable: {e}");
                return Ok(());
            }
        }
    }
    let (pt, ps) = (peer::median(peer_total), peer::median(peer_steady));
    println!("pyrender (EGL, llvmpipe): {pt:.1} images/s with start-up, {ps:.1} steady");
    println!("simrig / pyrender = {:.2}x with start-up, {:.2}x steady", simrig_total / pt, simrig_steady / ps);
    Ok(())
}
