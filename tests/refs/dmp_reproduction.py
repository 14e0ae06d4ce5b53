"""An independent rollout of simrig's skill.json against its demonstration (demo.mcap).

Reads the demonstration with the official `mcap` reader, cuts it into the sub-tasks at the
`/subtask` markers (each from the last sample at or before its start marker to the last sample at
or before its end marker), and integrates each sub-task's DMP with final velocity from the
skill file's parameters with SciPy's DOP853 at tight tolerances, directly in y (not in simrig's
deviation-from-the-moving-goal form): the moving goal from a 6x6 linear solve of its boundary
conditions (as movement_primitives does), the forcing term from the basis and weights, zero after
tau. Sub-task i+1 starts from sub-task i's end state. Prints JSON: per-joint RMS over the whole
demonstration (each sample once), per sub-task RMS and distance to the goal at tau, the ranges.

usage: python dmp_reproduction.py DEMO.mcap SKILL.json
"""
import json
import sys

import numpy as np
from mcap.reader import make_reader
from scipy.integrate import solve_ivp


def read_demo(path):
    times, q, marks, names = [], [], [], None
    with open(path, "rb") as f:
        for _schema, channel, msg in make_reader(f).iter_messages(log_time_order=True):
            t = msg.log_time * 1e-9
            if channel.topic == "/joint_states":
                d = json.loads(msg.data)
                names = d["name"]
                times.append(t)
                q.append(d["position"])
            elif channel.topic == "/subtask":
                d = json.loads(msg.data)
                marks.append((t, d["subtask"], d["event"]))
    spans, open_ = [], {}
    for t, name, event in marks:
        if event == "begin":
            open_[name] = t
        else:
            spans.append((name, open_.pop(name), t))
    return np.array(times), np.array(q, dtype=float), names, spans


def constraints(tau, y0, v0, g, vg, ag):
    """Quintic coefficients (in t) per DoF from (y0, v0, 0) at 0 to (g, vg, ag) at tau."""
    t = tau
    m = np.array([
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 2, 0, 0, 0],
        [1, t, t**2, t**3, t**4, t**5],
        [0, 1, 2 * t, 3 * t**2, 4 * t**3, 5 * t**4],
        [0, 0, 2, 6 * t, 12 * t**2, 20 * t**3],
    ], dtype=float)
    rhs = np.vstack([y0, v0, np.zeros_like(y0), g, vg, ag])
    return np.linalg.solve(m, rhs)


def moving_goal(c, t, tau, g):
    if t >= tau:
        return g, np.zeros_like(g), np.zeros_like(g)
    p = np.array([1, t, t**2, t**3, t**4, t**5])
    v = np.array([0, 1, 2 * t, 3 * t**2, 4 * t**3, 5 * t**4])
    a = np.array([0, 0, 2, 6 * t, 12 * t**2, 20 * t**3])
    return p @ c, v @ c, a @ c


def rollout(dmp, y0, v0, times):
    prm = dmp["params"]
    az, bz = prm["alpha_z"], prm["beta_z"]
    ax = prm["canonical"]["alpha_x"]
    tau = dmp["tau_demo"]
    centers = np.array(dmp["basis"]["centers"])
    widths = np.array(dmp["basis"]["widths"])
    w = np.array(dmp["weights"])
    g = np.array(dmp["g_demo"])
    y0d, gd = np.array(dmp["y0_demo"]), g
    scaling = prm["scaling"]
    s = np.ones_like(g)
    for j, scaled in enumerate(dmp["goal_scaled"]):
        if scaled:
            demo = gd[j] - y0d[j]
            s[j] = (g[j] - y0[j]) / demo if scaling == "goal_distance" else min(1.0, abs(g[j] - y0[j]) / abs(demo))
    c = constraints(tau, y0, v0, g, np.array(dmp["gd_demo"]) * s, np.array(dmp["gdd_demo"]) * s)
    x_end = np.exp(-ax)

    def forcing(t):
        x = np.exp(-ax * t / tau)
        if x < x_end * (1 - 1e-12):
            return np.zeros_like(g)
        psi = np.exp(-widths * (x - centers) ** 2)
        return x * (w @ psi) / max(psi.sum(), 1e-300)

    def rhs(t, state):
        n = len(g)
        y, yd = state[:n], state[n:]
        p, pd, pdd = moving_goal(c, t, tau, g)
        ydd = (az * (bz * (p - y) + tau * (pd - yd)) + tau**2 * pdd + s * forcing(t)) / tau**2
        return np.concatenate([yd, ydd])

    t_eval = times - times[0]
    # The forcing switches off at tau: integrate the two pieces separately.
    pieces = [t_eval[t_eval <= tau], t_eval[t_eval > tau]]
    state = np.concatenate([y0, v0])
    ys, t0 = [], 0.0
    for piece in pieces:
        if len(piece) == 0:
            continue
        sol = solve_ivp(rhs, (t0, piece[-1]), state, method="DOP853", t_eval=piece,
                        rtol=1e-12, atol=1e-14, max_step=tau / 200)
        ys.append(sol.y.T)
        state, t0 = sol.y[:, -1], piece[-1]
    out = np.vstack(ys)
    return out[:, : len(g)], out[:, len(g):]


def main():
    demo_path, skill_path = sys.argv[1], sys.argv[2]
    times, q, names, spans = read_demo(demo_path)
    skill = json.load(open(skill_path))
    arm = [names.index(n) for n in skill["skill"]["joint_names"]]
    q = q[:, arm]
    ranges = q.max(axis=0) - q.min(axis=0)
    segs = skill["skill"]["segments"]
    sq, count, per = np.zeros(len(arm)), 0, []
    y, v = None, None
    for i, (seg, (name, start, end)) in enumerate(zip(segs, spans)):
        assert seg["name"] == name, (seg["name"], name)
        a = max(np.searchsorted(times, start + 1e-9, side="right") - 1, 0)
        b = max(np.searchsorted(times, end + 1e-9, side="right") - 1, 0)
        dmp = seg["dmp"]
        if i == 0:
            y, v = np.array(dmp["y0_demo"]), np.array(dmp["yd0_demo"])
        ys, vs = rollout(dmp, y, v, times[a : b + 1])
        err = ys - q[a : b + 1]
        sq += (err[1:] ** 2).sum(axis=0) if i > 0 else (err**2).sum(axis=0)
        count += len(err) - (1 if i > 0 else 0)
        per.append({"name": name, "rms": np.sqrt((err**2).mean(axis=0)).tolist(),
                    "goal_error": np.abs(ys[-1] - q[b]).tolist()})
        y, v = ys[-1], vs[-1]
    print(json.dumps({"rms": np.sqrt(sq / count).tolist(), "ranges": ranges.tolist(), "subtasks": per}))


if __name__ == "__main__":
    main()
