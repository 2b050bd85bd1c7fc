#!/usr/bin/env bash
# The bridge benchmark: `quadctl emulate` on a pseudo-terminal and `quadctl bridge`
# driving it at 400 Hz for 30 s; prints the bridge's timing summary (tick period and
# lateness percentiles, command -> state round trip, controller time per tick).
set -euo pipefail
quadctl=${1:-target/release/quadctl}
out=$(mktemp -d)
# The emulator stops at stdin EOF: keep its stdin open for the run.
sleep 60 | "$quadctl" emulate --pty --duration 45 > "$out/emulator.out" 2> "$out/emulator.err" &
emulator=$!
trap 'kill "$emulator" 2>/dev/null || true; rm -rf "$out"' EXIT
for _ in $(seq 50); do
  grep -q '^PTY ' "$out/emulator.out" 2>/dev/null && break
  sleep 0.1
done
pty=$(awk '/^PTY /{print $2; exit}' "$out/emulator.out")
[ -n "$pty" ] || { echo "bench-bridge: the emulator printed no PTY line" >&2; exit 1; }
"$quadctl" bridge --port "$pty" --gait trot --vx 0.3 --stand 2 --duration 28 > "$out/bridge.json" || true
cat "$out/bridge.json"
