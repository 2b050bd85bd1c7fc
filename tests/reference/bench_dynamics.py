"""Per-call cost of RNEA, CRBA, ABA and all four foot Jacobians + dJ u: quadcore (Rust,
`cargo bench -p quadcore --bench dynamics`) beside Pinocchio 4.1.0 measured in the same run.

Pinocchio is timed in C++ in a tight loop (tests/reference/pinocchio_bench.cpp, built here against
the `pin` wheel's headers and libraries, calling the wheel's own compiled instantiations), with the
same batching and statistics as the Rust benchmark. Both run on the same states' distribution.
"""
import argparse
import json
import os
import subprocess
import sysconfig

import pinref
import robots

PREFIX = os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix")
SRC = os.path.join(robots.ROOT, "tests", "reference", "pinocchio_bench.cpp")
BIN = os.path.join(robots.ROOT, "target", "pinocchio_bench")
ALGS = ("rnea", "crba", "aba", "feet")


def build_pinocchio_bench():
    if os.path.exists(BIN) and os.path.getmtime(BIN) > os.path.getmtime(SRC):
        return
    os.makedirs(os.path.dirname(BIN), exist_ok=True)
    # The definitions Pinocchio's CMake config exports to its users.
    defs = [
        "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_MPL_LIMIT_LIST_SIZE=30",
        "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_FUSION_INVOKE_MAX_ARITY=12",
        "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "PINOCCHIO_WITH_URDFDOM",
    ]
    lib = os.path.join(PREFIX, "lib")
    cmd = ["g++", "-O3", "-DNDEBUG", "-std=c++17"] + [f"-D{d}" for d in defs]
    cmd += [f"-I{os.path.join(PREFIX, 'include')}", "-I/usr/include/eigen3", SRC, "-o", BIN]
    cmd += [f"-L{lib}", f"-Wl,-rpath,{lib}", "-lpinocchio_parsers", "-lpinocchio_default",
            "-lboost_filesystem", "-lboost_serialization", "-lurdfdom_model"]
    print("building the Pinocchio C++ benchmark (about 2 minutes) ...", flush=True)
    subprocess.run(cmd, check=True)


def json_lines(text):
    return [json.loads(l) for l in text.splitlines() if l.startswith("{")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quadctl", required=True)
    ap.add_argument("--robots", default="default,anymal_c")
    args = ap.parse_args()
    names = [r for r in args.robots.split(",") if r]
    all_r = robots.all_robots()
    build_pinocchio_bench()
    cmd = ["cargo", "bench", "-q", "-p", "quadcore", "--bench", "dynamics", "--"]
    cmd += [f"{n}={all_r[n]}" for n in names if n != "default"]
    ours = {}
    for r in json_lines(subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=robots.ROOT).stdout):
        ours[(r["robot"], r["algorithm"])] = (r["median_us"], r["p99_us"])
    print("Per call, microseconds, median / p99 (batches of 20 calls, 2000 batches).")
    print("feet = kinematics with velocities + the four feet's 3x18 Jacobians and dJ u.")
    print(f"{'robot':10} {'algorithm':9} {'quadcore':>18} {'Pinocchio 4.1.0':>18} {'ratio':>7}")
    for name in names:
        info = pinref.inspect(args.quadctl, all_r[name])
        feet = []
        for leg in info["legs"]:
            feet += [leg["foot"]["body_link"]] + [repr(x) for x in leg["foot"]["offset"]]
        out = subprocess.run([BIN, all_r[name]] + feet, check=True, capture_output=True, text=True).stdout
        pin_t = {r["algorithm"]: (r["median_us"], r["p99_us"]) for r in json_lines(out)}
        for alg in ALGS:
            om, op = ours[(name, alg)]
            pm, pp = pin_t[alg]
            print(f"{name:10} {alg:9} {om:8.3f} / {op:7.3f} {pm:8.3f} / {pp:7.3f} {pm / om:6.2f}x")
    print("ratio = Pinocchio median / quadcore median (above 1: quadcore is faster)")


if __name__ == "__main__":
    main()
