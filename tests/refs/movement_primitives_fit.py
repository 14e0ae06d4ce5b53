"""movement_primitives (PyPI) fitted to the same demonstration as simrig's skill.json: one
DMPWithFinalVelocity (Mülling et al. 2013) per sub-task, 30 weights per joint unless told, imitated
from the sub-task's samples (the same cut as simrig's: from the last sample at or before the start
marker to the last at or before the end marker), rolled out open loop from the sub-task's own
demonstrated start at the demonstration's sampling. Prints JSON: per-joint RMS over the whole
demonstration (each sample once), per sub-task RMS and distance to the goal at tau.

usage: python movement_primitives_fit.py DEMO.mcap SKILL.json [N_WEIGHTS]
"""
import json
import sys

import numpy as np
from movement_primitives.dmp import DMPWithFinalVelocity

from dmp_reproduction import read_demo


def main():
    demo_path, skill_path = sys.argv[1], sys.argv[2]
    n_weights = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    times, q, names, spans = read_demo(demo_path)
    skill = json.load(open(skill_path))
    arm = [names.index(n) for n in skill["skill"]["joint_names"]]
    q = q[:, arm]
    sq, count, per = np.zeros(len(arm)), 0, []
    for i, (name, start, end) in enumerate(spans):
        a = max(np.searchsorted(times, start + 1e-9, side="right") - 1, 0)
        b = max(np.searchsorted(times, end + 1e-9, side="right") - 1, 0)
        t = times[a : b + 1] - times[a]
        y = q[a : b + 1]
        dt = float(np.mean(np.diff(t)))
        dmp = DMPWithFinalVelocity(n_dims=len(arm), execution_time=t[-1], dt=dt,
                                   n_weights_per_dim=n_weights)
        dmp.imitate(t, y)
        dmp.configure(start_y=y[0], goal_y=y[-1])
        _, ys = dmp.open_loop()
        n = min(len(ys), len(y))
        err = ys[:n] - y[:n]
        sq += (err[1:] ** 2).sum(axis=0) if i > 0 else (err**2).sum(axis=0)
        count += n - (1 if i > 0 else 0)
        per.append({"name": name, "rms": np.sqrt((err**2).mean(axis=0)).tolist(),
                    "goal_error": np.abs(ys[n - 1] - y[-1]).tolist(), "samples": [int(n), len(y)]})
    print(json.dumps({"rms": np.sqrt(sq / count).tolist(), "subtasks": per}))


if __name__ == "__main__":
    main()
