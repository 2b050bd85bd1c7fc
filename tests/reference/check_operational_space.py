"""Checks the swing re-aim bound that `quadctl inspect` reports against Pinocchio.

`swing_retarget_acceleration` (docs/ALGORITHMS.md 4.5) is the horizontal foot acceleration
every leg can give its foot in the air at the standing joints: per leg and horizontal axis d,
the operational-space torques tau = J^T Lambda d, Lambda = (J M^-1 J^T)^-1 (J the foot's
3 x 3 Jacobian in the leg's joints, M the leg's block of the mass matrix), scaled up to the
first joint at its URDF effort limit; the least over legs and axes. Recomputed here from
Pinocchio's CRBA, frame Jacobians and effort limits; must agree to 1e-9 relative.
"""
import argparse
import sys

import numpy as np

import pinref
import robots

TOL = 1e-9


def bound(ref, info):
    q = np.zeros(7 + ref.nj)
    q[3] = 1.0
    q[7:] = info["standing_joints"]
    r = ref.evaluate(q, np.zeros(6 + ref.nj), np.zeros(6 + ref.nj))
    effort = [ref.model.effortLimit[v] for v in ref.v_idx]
    least = np.inf
    for k, foot in enumerate(r["feet"]):
        dofs = [6 + 3 * k + i for i in range(3)]
        J = foot["J"][:, dofs]
        M = r["M"][np.ix_(dofs, dofs)]
        lam = np.linalg.inv(J @ np.linalg.inv(M) @ J.T)
        for d in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
            tau = J.T @ lam @ d
            for i in range(3):
                e = effort[3 * k + i]
                if np.isfinite(e) and e > 0 and abs(tau[i]) > 0:
                    least = min(least, e / abs(tau[i]))
    return least


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quadctl", required=True)
    ap.add_argument("--robots", default="default,anymal_c,solo12,go1,a1,go2,anymal_b,hyq")
    args = ap.parse_args()
    all_r = robots.all_robots()
    failed = 0
    for name in args.robots.split(","):
        urdf = all_r[name]
        info = pinref.inspect(args.quadctl, urdf)
        ref = pinref.Reference(urdf, info)
        ours = info["swing_retarget_acceleration"]
        theirs = bound(ref, info)
        err = abs(ours - theirs) / theirs
        ok = err <= TOL
        failed += not ok
        print(f"{'ok' if ok else 'FAIL':4} {name:9} swing re-aim bound {ours:9.3f} m/s^2, Pinocchio {theirs:9.3f}  relative error {err:.1e}")
    print(f"operational space: {len(args.robots.split(',')) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
