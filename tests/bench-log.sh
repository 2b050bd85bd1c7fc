#!/usr/bin/env bash
# The cost of an MCAP log: `quadctl sim` (trot 0.5 m/s, 20 s, flat out) without
# and with `--log FILE.mcap`: the real-time factors, the writer thread's time
# per tick (encoding and writing, off the loop), the tick's time handing a
# sample over, the file's size and the samples dropped.
set -euo pipefail
quadctl=${1:-target/release/quadctl}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$quadctl" sim --gait trot --vx 0.5 --duration 20 > "$out/plain.json"
"$quadctl" sim --gait trot --vx 0.5 --duration 20 --log "$out/run.mcap" > "$out/logged.json"
python3 - "$out/plain.json" "$out/logged.json" "$out/run.mcap" <<'PY'
import json, os, sys
plain, logged = (json.load(open(p)) for p in sys.argv[1:3])
log = logged["log"]
mb = os.path.getsize(sys.argv[3]) / 1e6
ticks = logged["control_ticks"]
print(f"log-bench: sim real-time factor {plain['real_time_factor']:.2f} without a log, {logged['real_time_factor']:.2f} with --log FILE.mcap")
print(f"log-bench: per tick: writer thread {log['writer_us_per_sample']:.0f} us (off the loop), hand-over on the tick {log['handover_us_per_sample']:.2f} us")
print(f"log-bench: {ticks} ticks, {log['messages']} messages, {mb:.1f} MB ({1e3 * mb / max(ticks, 1):.2f} kB a tick), {log['dropped']} dropped")
PY
