#!/usr/bin/env bash
# The gait search's figures: variants per second natively on 1 and 2 threads
# (the page's search: 8 quick variants of the trot at 0.5 m/s, seed 1, the
# same the page benchmark runs in one Web Worker), the presets' scores at 0.5
# and 1.0 m/s (each one evaluated as the search evaluates its variants), and
# the best a 48-variant search from the trot finds at each speed.
set -euo pipefail
quadctl=${1:-target/release/quadctl}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for t in 1 2; do
  "$quadctl" search --gait trot --vx 0.5 --budget 8 --population 8 --seed 1 --quick --threads "$t" \
    --out "$out/quick-$t.jsonl" > "$out/quick-$t.txt" 2> /dev/null
  echo "search-bench: 8 quick variants on $t thread(s): $(grep -o '[0-9.]* variants/s' "$out/quick-$t.txt")"
done
for v in 0.5 1.0; do
  for g in static_walk trot flying_trot pace bound pronk gallop; do
    "$quadctl" search --gait "$g" --vx "$v" --budget 1 --threads 1 --out "$out/preset-$g-$v.jsonl" > /dev/null 2>&1
  done
  "$quadctl" search --gait trot --vx "$v" --budget 48 --population 8 --seed 1 \
    --out "$out/search-$v.jsonl" --best "$out/best-$v.gait.json" > "$out/search-$v.txt" 2> /dev/null || true
done
python3 - "$out" <<'PY'
import glob, json, os, sys
out = sys.argv[1]
def results(path):
    with open(path) as f:
        return [json.loads(l) for l in f.read().splitlines()[1:] if l.strip()]
for v in ("0.5", "1.0"):
    presets = []
    for p in sorted(glob.glob(f"{out}/preset-*-{v}.jsonl")):
        r = results(p)[0]
        name = os.path.basename(p)[len("preset-"):-len(f"-{v}.jsonl")]
        what = f"CoT {r['cost_of_transport']:.3f}, push margin {r['push_margin'] or 0:.1f} N s" if r["walks"] else (
            f"infeasible ({','.join(r['reasons'])})" if not r["simulated"] else
            f"fell at {r['fell_at']:.1f} s" if r["fell_at"] is not None else "missed the command")
        presets.append((name, r))
        print(f"search-bench: {v} m/s preset {name:12} {what}")
    walking = [(n, r) for n, r in presets if r["walks"]]
    best = min(walking, key=lambda x: x[1]["objective"]) if walking else None
    found = sorted(results(f"{out}/search-{v}.jsonl"), key=lambda r: (r["objective"], r["id"]))
    top = next((r for r in found if r["walks"]), None)
    n_walk = sum(r["walks"] for r in found)
    line = f"search-bench: {v} m/s: the best preset {best[0]} at CoT {best[1]['cost_of_transport']:.3f}" if best else f"search-bench: {v} m/s: no preset walks"
    if top:
        g = top["gait"]
        duty = "/".join(f"{(g['legs'][k]['liftoff'] - g['legs'][k]['touchdown']) % 1:.2f}" for k in ("LF", "RF", "LH", "RH"))
        line += (f"; the search from the trot (48 variants, {n_walk} walk) found CoT {top['cost_of_transport']:.3f}"
                 f" (push margin {top['push_margin'] or 0:.1f} N s), variant {top['id']}: cycle {g['cycle_s']:.3f} s, duties {duty}")
    else:
        line += f"; the search from the trot found no walking variant in {len(found)}"
    print(line)
PY
