"""The gait search over a local Ray cluster with one and with two one-CPU
worker nodes (and a head that runs no task), beside the same search on this
machine's threads: variants per second and the scaling efficiency. The
search is the page's and `tests/bench-search.sh`'s: 8 quick variants of the
trot at 0.5 m/s, seed 1, one generation. `make bench` runs it."""
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "tests"))

import quadcore  # noqa: E402
from quadcore import ray_search  # noqa: E402
from test_ray import Cluster  # noqa: E402

SEARCH = dict(budget=8, population=8, seed=1, evaluation=quadcore.evaluation_settings("quick"))


def timed(run):
    t0 = time.monotonic()
    s = run()
    return s, time.monotonic() - t0


def on_ray(workers):
    """One cluster size, in a process of its own: Ray's client keeps the
    first cluster's token for the process's life."""
    with tempfile.TemporaryDirectory() as tmp:
        c = Cluster(tmp)
        try:
            c.up(workers)
            r, wall = timed(lambda: ray_search.search("trot", 0.5, **SEARCH))
        finally:
            c.down()
    print(json.dumps({"n": len(r.results()), "wall": wall, "ranking": [x["id"] for x in r.ranking()]}))


def main():
    rates = {}
    for threads in (1, 2):
        s, wall = timed(lambda: quadcore.search("trot", 0.5, threads=threads, **SEARCH))
        rates[f"local {threads}"] = len(s.results()) / wall
        print(f"ray-bench: on this machine, {threads} thread(s): {len(s.results())} variants in {wall:.1f} s, {rates[f'local {threads}']:.3f} variants/s")
    ranking = [r["id"] for r in s.ranking()]
    for workers in (1, 2):
        out = subprocess.run([sys.executable, __file__, "--ray", str(workers)], check=True, capture_output=True, text=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rates[f"ray {workers}"] = r["n"] / r["wall"]
        same = r["ranking"] == ranking
        print(f"ray-bench: Ray, {workers} worker node(s): {r['n']} variants in {r['wall']:.1f} s, {rates[f'ray {workers}']:.3f} variants/s (ranking {'equal to' if same else 'DIFFERENT from'} the local run's)")
    eff = rates["ray 2"] / (2 * rates["ray 1"])
    print(f"ray-bench: scaling from 1 to 2 Ray workers: {rates['ray 2'] / rates['ray 1']:.2f}x ({100 * eff:.0f} % efficiency); Ray with 1 worker against 1 local thread: {100 * rates['ray 1'] / rates['local 1']:.0f} %")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--ray":
        on_ray(int(sys.argv[2]))
    else:
        main()
