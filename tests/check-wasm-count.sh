#!/usr/bin/env bash
# Fails unless a wasm-bindgen-test log shows tests that really ran: a runner
# that skips everything still exits 0, so the count is the proof.
set -euo pipefail
log=$1
min=${2:-1}
line=$(grep -E '^test result: ok\. [0-9]+ passed' "$log" | tail -n 1 || true)
if [ -z "$line" ]; then
  echo "check-wasm-count: no passing test summary in $log" >&2
  exit 1
fi
n=$(sed -E 's/^test result: ok\. ([0-9]+) passed.*/\1/' <<<"$line")
if [ "$n" -lt "$min" ]; then
  echo "check-wasm-count: only $n wasm tests ran (expected at least $min)" >&2
  exit 1
fi
echo "check-wasm-count: $n wasm tests ran in $(basename "$log" .log)"
