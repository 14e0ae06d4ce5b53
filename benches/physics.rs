//! Physics throughput of the cell (arm + gripper + tray + part, dt 1 ms) on one core, with the
//! same URDF stepped by PyBullet in the same run as the peer.
//!
//! `cargo bench --bench physics` (`make bench` sets up the peer's virtualenv).

#[path = "peer.rs"]
mod peer;

use simrig::scenario::Scenario;
use simrig::world::World;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scenario = Scenario::load(root.join("scenarios/brass_bushing.yaml"))?;
    let steps = 5000;
    let mut rates = Vec::new();
    for _ in 0..5 {
        let mut world = World::from_scenario(&scenario)?;
        world.hold_position();
        world.run_for(0.2)?;
        let t0 = Instant::now();
        for _ in 0..steps {
            world.step()?;
        }
        rates.push(steps as f64 / t0.elapsed().as_secs_f64());
    }
    let simrig = peer::median(rates);
    let dt = scenario.file.cell.dt.get();
    let iterations = scenario.file.cell.solver_iterations;
    println!(
        "simrig (rapier3d 0.36, {iterations} iteration(s)): {simrig:.0} steps/s, real-time factor {:.0}x at dt = {} ms",
        simrig * dt,
        dt * 1e3
    );
    let urdf = root
        .join("sim/robots/simrig_arm/simrig_arm.urdf")
        .to_string_lossy()
        .into_owned();
    for iterations in [0, 1] {
        let mut peer_rates = Vec::new();
        for _ in 0..3 {
            match peer::run_peer(
                "pybullet_cell.py",
                &[urdf.clone(), steps.to_string(), iterations.to_string()],
            ) {
                Ok(kv) => peer_rates.push(kv.get("steps_per_s").copied().unwrap_or(f64::NAN)),
                Err(e) => {
                    println!("pybullet peer unavailable: {e}");
                    return Ok(());
                }
            }
        }
        let pb = peer::median(peer_rates);
        let label = if iterations == 0 {
            "default 50 iterations".to_string()
        } else {
            format!("{iterations} iterations")
        };
        println!(
            "pybullet 3.2.7 ({label}): {pb:.0} steps/s, real-time factor {:.0}x; simrig / pybullet = {:.2}x",
            pb * dt,
            simrig / pb
        );
    }
    Ok(())
}
