"""Checks `quadctl dynamics` against Pinocchio on third-party quadrupeds at random states.

Every quantity must agree to 1e-9 relative (max-norm of the difference over max-norm of
Pinocchio's value). Exits non-zero on any disagreement; prints the worst error per quantity.
"""
import argparse
import sys

import numpy as np

import pinref
import robots

TOL = 1e-9


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quadctl", required=True)
    ap.add_argument("--states", type=int, default=100)
    ap.add_argument("--robots", default="default,anymal_c,solo12,go1,a1,go2,anymal_b,hyq")
    args = ap.parse_args()
    rng = np.random.default_rng(20261215)
    all_r = robots.all_robots()
    passed = failed = 0
    for name in args.robots.split(","):
        urdf = all_r[name]
        info = pinref.inspect(args.quadctl, urdf)
        ref = pinref.Reference(urdf, info)
        mass_err = abs(sum(i.mass for i in ref.model.inertias) - info["total_mass"]) / info["total_mass"]
        states = [ref.random_state(rng) for _ in range(args.states)]
        ours = pinref.run_quadctl(args.quadctl, urdf, states)
        worst = {"mass": mass_err}
        for (q, u, du), o in zip(states, ours):
            if "error" in o:
                raise SystemExit(f"{name}: quadctl refused a state: {o['error']}")
            r = ref.evaluate(q, u, du)
            for key in ("M", "h", "tau", "ddu", "com", "Jcom"):
                worst[key] = max(worst.get(key, 0.0), rel(o[key], r[key]))
            for fo, fr in zip(o["feet"], r["feet"]):
                worst["foot p"] = max(worst.get("foot p", 0.0), rel(fo["p"], fr["p"]))
                worst["foot J"] = max(worst.get("foot J", 0.0), rel(fo["J"], fr["J"]))
                worst["foot dJu"] = max(worst.get("foot dJu", 0.0), rel(fo["dJu"], fr["dJu"]))
        bad = {k: v for k, v in worst.items() if not v <= TOL}
        line = "  ".join(f"{k} {v:.1e}" for k, v in worst.items())
        status = "ok" if not bad else "FAIL"
        print(f"{status:4} {name:9} {len(states)} states  worst relative error: {line}")
        if bad:
            failed += 1
        else:
            passed += 1
    print(f"reference: {passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
