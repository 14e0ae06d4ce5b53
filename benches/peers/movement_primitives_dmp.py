"""Peer for benches/dmp.rs: fit and open-loop rollout of movement_primitives' DMP with final
velocity (the model simrig fits: Mülling et al. 2013).

7 DoF x 1000 samples x 50 weights per DoF, the same demonstration shape as the Rust bench.
Prints `movement_primitives fit_ms=<float> rollout_ms=<float>` (medians over repeats).
"""
import statistics
import sys
import time

import numpy as np
from movement_primitives.dmp import DMPWithFinalVelocity

repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
n, dofs, T = 1000, 7, 2.0
t = np.linspace(0.0, T, n)
s = t / T
mj = s**3 * (10 - 15 * s + 6 * s * s)
bump = np.sin(np.pi * s) ** 2
y0 = np.array([0.1, -0.5, 1.0, 0.0, 0.7, -1.2, 0.3])
g = np.array([0.9, 0.2, 0.4, 1.1, -0.3, -0.4, 1.5])
Y = y0 + np.outer(mj, g - y0) + 0.15 * np.outer(bump, (np.arange(dofs) - 3.0) / 3.0)
dt = t[1] - t[0]
fits, rolls = [], []
for _ in range(repeats):
    dmp = DMPWithFinalVelocity(n_dims=dofs, execution_time=T, dt=dt, n_weights_per_dim=50)
    a = time.perf_counter()
    dmp.imitate(t, Y)
    b = time.perf_counter()
    dmp.configure(start_y=y0, goal_y=g)
    dmp.open_loop()
    c = time.perf_counter()
    fits.append((b - a) * 1e3)
    rolls.append((c - b) * 1e3)
print(f"movement_primitives fit_ms={statistics.median(fits):.3f} rollout_ms={statistics.median(rolls):.3f}")
