//! DMP fit and rollout time, 7 DoF x 1000 samples x 50 basis functions, with the PyPI package
//! movement_primitives (its DMPWithFinalVelocity class, the model simrig fits) on the same
//! demonstration in the same run. simrig's fit is timed with each regression (the default
//! trajectory-space ridge, and LWR).
//!
//! `cargo bench --bench dmp`.

#[path = "peer.rs"]
mod peer;

use simrig::dmp::{Dmp, DmpParams, Regression, Trajectory};
use std::hint::black_box;
use std::time::Instant;

fn demo() -> Trajectory {
    let (n, dofs, duration) = (1000, 7, 2.0);
    let y0 = [0.1, -0.5, 1.0, 0.0, 0.7, -1.2, 0.3];
    let g = [0.9, 0.2, 0.4, 1.1, -0.3, -0.4, 1.5];
    let mut d = Trajectory::default();
    for k in 0..n {
        let t = duration * k as f64 / (n - 1) as f64;
        let s = t / duration;
        let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let bump = (std::f64::consts::PI * s).sin().powi(2);
        d.t.push(t);
        d.y.push(
            (0..dofs)
                .map(|j| y0[j] + (g[j] - y0[j]) * mj + 0.15 * (j as f64 - 3.0) / 3.0 * bump)
                .collect(),
        );
    }
    d
}

/// 50 basis functions, the default regression unless told.
fn params(regression: Option<Regression>) -> DmpParams {
    let d = DmpParams::default();
    DmpParams {
        n_basis: 50,
        regression: regression.unwrap_or(d.regression),
        ..d
    }
}

fn main() -> anyhow::Result<()> {
    let d = demo();
    let dt = d.t[1] - d.t[0];
    let (mut fits, mut lwr_fits, mut rolls) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..50 {
        let a = Instant::now();
        let dmp = black_box(Dmp::fit(std::slice::from_ref(&d), params(None))?);
        let b = Instant::now();
        // Open loop over the demonstration's 1000 samples, as movement_primitives' open_loop().
        let goal = d.y.last().cloned().unwrap_or_default();
        let mut r = dmp.start(&d.y[0], &[0.0; 7], &goal, 2.0)?;
        let mut out = Vec::with_capacity(d.t.len());
        for _ in 1..d.t.len() {
            r.step(dt, None);
            out.push(r.y.clone());
        }
        black_box(&out);
        let c = Instant::now();
        black_box(Dmp::fit(
            std::slice::from_ref(&d),
            params(Some(Regression::Lwr)),
        )?);
        lwr_fits.push(c.elapsed().as_secs_f64() * 1e3);
        fits.push((b - a).as_secs_f64() * 1e3);
        rolls.push((c - b).as_secs_f64() * 1e3);
    }
    println!(
        "simrig dmp fit with LWR instead: {:.3} ms",
        peer::median(lwr_fits)
    );
    let (fit, roll) = (peer::median(fits), peer::median(rolls));
    println!("simrig dmp (7 DoF x 1000 samples x 50 basis): fit {fit:.3} ms, rollout {roll:.3} ms");
    match peer::run_peer("movement_primitives_dmp.py", &["5".to_string()]) {
        Ok(kv) => {
            let (pf, pr) = (
                kv.get("fit_ms").copied().unwrap_or(f64::NAN),
                kv.get("rollout_ms").copied().unwrap_or(f64::NAN),
            );
            println!("movement_primitives DMP: fit {pf:.3} ms, rollout {pr:.3} ms");
            println!(
                "ratio (movement_primitives / simrig): fit {:.0}x, rollout {:.0}x",
                pf / fit,
                pr / roll
            );
        }
        Err(e) => println!("movement_primitives peer unavailable: {e}"),
    }
    Ok(())
}
