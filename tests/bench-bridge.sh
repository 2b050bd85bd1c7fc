#!/usr/bin/env bash
# The bridge benchmark: `quadctl emulate` on a pseudo-terminal and `quadctl bridge`
# driving it at 400 Hz for 30 s (2 s standing, 28 s trotting at 0.3 m/s). Prints
# the tick period and lateness percentiles, the command -> state round trip, the
# controller time per tick and the CPU use of both processes, then both summaries.
# Further arguments go to the bridge; BENCH_LOG=mcap adds an MCAP log (in the
# run's scratch folder), to see what logging does to the lateness.
set -euo pipefail
quadctl=${1:-target/release/quadctl}
shift || true
out=$(mktemp -d)
# The emulator stops at stdin EOF: its stdin is a fifo held open by fd 3 for the run.
mkfifo "$out/emulator.in"
"$quadctl" emulate --pty --duration 45 < "$out/emulator.in" > "$out/emulator.out" 2> "$out/emulator.err" &
emulator=$!
exec 3> "$out/emulator.in"
trap 'kill "$emulator" 2>/dev/null || true; rm -rf "$out"' EXIT
for _ in $(seq 50); do
  grep -q '^PTY ' "$out/emulator.out" 2>/dev/null && break
  sleep 0.1
done
pty=$(awk '/^PTY /{print $2; exit}' "$out/emulator.out")
log=()
[ "${BENCH_LOG:-}" = mcap ] && log=(--log "$out/bridge.mcap")
[ -n "$pty" ] || { echo "bench-bridge: the emulator printed no PTY line" >&2; exit 1; }
"$quadctl" bridge --port "$pty" --gait trot --vx 0.3 --stand 2 --duration 28 "${log[@]}" "$@" < /dev/null > "$out/bridge.json" || true
# Closing its stdin ends the emulator; its summary is its last line.
exec 3>&-
wait "$emulator" || true
python3 - "$out/bridge.json" "$out/emulator.out" <<'PY'
import json, sys
b = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
lines = [l for l in open(sys.argv[2]).read().splitlines() if l.startswith("{")]
e = json.loads(lines[-1]) if lines else {}
period = 1e6 / b["rate_hz"]
lat, per, rtt, ctl = b["lateness_us"], b["period_us"], b["round_trip_us"], b["controller_us"]
print(f"bridge-bench: {b['ticks']} ticks at {b['rate_hz']:.0f} Hz, exit: {b['exit']}, realtime scheduling: {b['realtime']}")
print(f"bridge-bench: lateness p50 {lat['p50']:.0f} us, p99 {lat['p99']:.0f} us ({100 * lat['p99'] / period:.1f} % of the {period:.0f} us period; goal < 10 %), max {lat['max']:.0f} us")
print(f"bridge-bench: period p50 {per['p50']:.0f} us, p99 {per['p99']:.0f} us, max {per['max']:.0f} us")
print(f"bridge-bench: round trip command -> state p50 {rtt['p50']:.0f} us, p99 {rtt['p99']:.0f} us, max {rtt['max']:.0f} us")
print(f"bridge-bench: controller per tick p50 {ctl['p50']:.0f} us, p99 {ctl['p99']:.0f} us; stale commands {b['stale_commands']}")
c = b.get("cpu_percent", {})
print(f"bridge-bench: CPU (% of one core) bridge {c.get('process')} (tick thread {c.get('tick_thread')}, controller {c.get('controller_thread')}), emulator {e.get('cpu_percent')}")
print(f"bridge-bench: robot fell: {e.get('fell')}, watchdog trips: {e.get('watchdog_trips')}")
if "log" in b:
    l = b["log"]
    print(f"bridge-bench: logging to MCAP: writer thread {l['writer_us_per_sample']:.0f} us a tick (off the loop), hand-over on the tick {l['handover_us_per_sample']:.2f} us, {l['dropped']} of {l['samples'] + l['dropped']} samples dropped")
PY
echo "bridge summary: $(cat "$out/bridge.json")"
