#!/usr/bin/env python3
"""Times DAQP (PyPI `daqp`) on the QPs that core/benches/qp_solvers.rs exports and
prints its numbers beside the Rust solvers'.

    CARGO_TARGET_DIR=target cargo bench -p quadcore --bench qp_solvers
    .venv/bin/python tests/reference/bench_qp.py [target/qp_problems.json]

Per problem kind, DAQP solves the perturbed ("next") problem of every pair cold,
and warm (sense flag 1 on the rows active at the base problem's solution, the
active set the Rust warm start gets). Reported per solve:
  * daqp_*_internal: DAQP's own setup_time + solve_time (C timers), median/p99;
  * daqp_*_wall: wall time per call in a tight Python loop minus the call
    overhead, measured as the wall time minus the internal time of a 1-variable
    problem with the same call shape (median).
Objectives are checked against the Rust active-set solver's (1e-6 relative).
"""
import json
import os
import sys
import time

import numpy as np

try:
    import daqp
except ImportError:  # pragma: no cover
    sys.exit("daqp missing: .venv/bin/pip install daqp")

EQ = 5  # DAQP sense: active + immutable = equality
WARM = 1  # DAQP sense: active (warm start)


def arrays(p):
    n = len(p["g"])
    H = np.array(p["H"], dtype=float).reshape(n, n)
    f = np.array(p["g"], dtype=float)
    a_eq = np.array(p["A_eq"], dtype=float).reshape(-1, n)
    a_in = np.array(p["A_in"], dtype=float).reshape(-1, n)
    A = np.ascontiguousarray(np.vstack([a_eq, a_in]))
    bu = np.concatenate([p["b_eq"], p["b_in"]]).astype(float)
    bl = np.concatenate([p["b_eq"], np.full(len(p["b_in"]), -1e30)]).astype(float)
    sense = np.concatenate(
        [np.full(len(p["b_eq"]), EQ), np.zeros(len(p["b_in"]))]
    ).astype(np.int32)
    return H, f, A, bu, bl, sense, len(p["b_eq"])


def pct(v, q):
    v = sorted(v)
    return v[int(round((len(v) - 1) * q))]


def time_calls(problems, reps):
    internal, wall = [], []
    for _ in range(reps):
        for args in problems:
            t = time.perf_counter()
            _, _, flag, info = daqp.solve(*args)
            wall.append(1e6 * (time.perf_counter() - t))
            internal.append(1e6 * (info["setup_time"] + info["solve_time"]))
            if flag != 1:
                raise RuntimeError(f"daqp exitflag {flag}")
    return internal, wall


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.environ.get("CARGO_TARGET_DIR", "target"), "qp_problems.json"
    )
    with open(path) as fh:
        kinds = json.load(fh)
    # Call overhead: a 1-variable problem through the same call.
    tiny = (
        np.eye(1), np.zeros(1), np.ones((1, 1)), np.ones(1), -np.ones(1),
        np.zeros(1, dtype=np.int32),
    )
    ti, tw = time_calls([tiny], 5000)
    overhead = pct(tw, 0.5) - pct(ti, 0.5)
    print(json.dumps({"daqp_call_overhead_us": round(overhead, 2)}))
    for kind in kinds:
        cold, warm = [], []
        for pair in kind["pairs"]:
            H, f, A, bu, bl, sense, meq = arrays(pair["next"])
            x, fval, flag, _ = daqp.solve(H, f, A, bu, bl, sense)
            ref = pair["next_objective"]
            if flag != 1 or abs(fval - ref) > 1e-6 * (1 + abs(ref)):
                raise RuntimeError(f"daqp {fval} (flag {flag}) vs active set {ref}")
            cold.append((H, f, A, bu, bl, sense))
            ws = sense.copy()
            for i in pair["base_active"]:
                ws[meq + i] = WARM
            warm.append((H, f, A, bu, bl, ws))
        reps = max(1, 4000 // len(cold))
        rows = []
        for name, probs in (("daqp_cold", cold), ("daqp_warm", warm)):
            internal, wall = time_calls(probs, reps)
            rows.append((name + "_internal", pct(internal, 0.5), pct(internal, 0.99)))
            rows.append((name + "_wall", pct(wall, 0.5) - overhead, pct(wall, 0.99) - overhead))
        for name, med, p99 in rows:
            print(json.dumps({
                "problem": kind["problem"], "solver": name,
                "median_us": round(med, 2), "p99_us": round(p99, 2),
            }))
        daqp_cold = rows[0][1]
        print(json.dumps({
            "problem": kind["problem"],
            "active_set_cold_median_us": round(kind["active_set_cold_median_us"], 2),
            "active_set_warm_median_us": round(kind["active_set_warm_median_us"], 2),
            "clarabel_cold_median_us": round(kind["clarabel_cold_median_us"], 2),
            "daqp_cold_internal_median_us": round(daqp_cold, 2),
            "active_set_cold_over_daqp_cold": round(
                kind["active_set_cold_median_us"] / daqp_cold, 2),
        }))


if __name__ == "__main__":
    main()
