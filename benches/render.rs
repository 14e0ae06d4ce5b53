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
    let n = 200;
    let mut rates = Vec::new();
    let mut adapter = String::new();
    for _ in 0..3 {
        let opts = DatasetOptions { images: Some(n), format: None, out: Some(tmp.path().join("ds")), recordings_root: tmp.path().to_path_buf(), progress: false, interrupt: None };
        let out = dataset(&scenario, &opts)?;
        adapter = out.adapter.clone();
        rates.push(n as f64 / out.seconds);
    }
    let simrig = peer::median(rates);
    println!("simrig dataset ({n} images 640x480, {adapter}): {simrig:.1} images/s, 500 images in {:.1} s", 500.0 / simrig);
    let mesh = root.join("sim/parts/brass_bushing/bushing.stl").to_string_lossy().into_owned();
    let mut peer_rates = Vec::new();
    for _ in 0..3 {
        match peer::run_peer("pyrender_dataset.py", &[mesh.clone(), n.to_string()]) {
            Ok(kv) => peer_rates.push(kv.get("images_per_s").copied().unwrap_or(f64::NAN)),
            Err(e) => {
                println!("pyrender peer unavailable: {e}");
                return Ok(());
            }
        }
    }
    let pr = peer::median(peer_rates);
    println!("pyrender (EGL, llvmpipe): {pr:.1} images/s; simrig / pyrender = {:.2}x", simrig / pr);
    Ok(())
}
