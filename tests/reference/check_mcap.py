"""The MCAP logs of `quadctl sim` and `quadctl bridge`, read by the `mcap`
package from PyPI (the reader the Python tools use): every channel is there
with its schema, one message a tick on each per-tick channel, the timestamps
inside the messages agree with the log times, and the URDF is attached.

    python check_mcap.py --quadctl target/release/quadctl
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

from mcap.reader import make_reader

CHANNELS = [
    "/robot_description",
    "/joint_states",
    "/tf",
    "/contact_forces",
    "/command",
    "/estimator",
    "/plan",
    "/markers",
]
PER_TICK = ["/joint_states", "/tf", "/contact_forces", "/command", "/estimator", "/markers"]


def fail(what):
    print(f"check_mcap: FAILED: {what}", file=sys.stderr)
    sys.exit(1)


def check(path, ticks, dropped, link):
    """Reads `path`; fails unless it holds `ticks - dropped` ticks on every
    per-tick channel. Returns the messages per topic."""
    want = sorted(CHANNELS + (["/link"] if link else []))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            fail(f"{path}: no summary section (the file was not finished)")
        topics = sorted(c.topic for c in summary.channels.values())
        if topics != want:
            fail(f"{path}: channels {topics}, expected {want}")
        for c in summary.channels.values():
            s = summary.schemas.get(c.schema_id)
            if s is None or s.encoding != "jsonschema" or c.message_encoding != "json":
                fail(f"{path}: {c.topic} has no JSON schema")
            json.loads(s.data)
        counts = {t: 0 for t in want}
        last = {}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            body = json.loads(message.data)
            stamp = body.get("timestamp")
            if stamp is not None:
                ns = stamp["sec"] * 1_000_000_000 + stamp["nsec"]
                if ns != message.log_time:
                    fail(f"{path}: {channel.topic}: timestamp {ns} != log time {message.log_time}")
            if channel.topic == "/joint_states":
                if len(body["name"]) != 12 or len(body["position"]) != 12:
                    fail(f"{path}: a joint state without its 12 joints")
                if message.log_time < last.get(channel.topic, 0):
                    fail(f"{path}: the log time went back")
                last[channel.topic] = message.log_time
        attachments = [a.name for a in reader.iter_attachments()]
        if "robot.urdf" not in attachments:
            fail(f"{path}: no robot.urdf attached ({attachments})")
    logged = counts["/joint_states"]
    if not (logged <= ticks <= logged + dropped):
        fail(f"{path}: {logged} joint states for {ticks} ticks ({dropped} dropped)")
    for t in PER_TICK + (["/link"] if link else []):
        if counts[t] != logged:
            fail(f"{path}: {t} has {counts[t]} messages, /joint_states {logged}")
    if counts["/plan"] < 1 or counts["/robot_description"] < 1:
        fail(f"{path}: no plan or no robot description: {counts}")
    return counts


def run_sim(quadctl, out):
    path = os.path.join(out, "sim.mcap")
    r = subprocess.run(
        [quadctl, "sim", "--vx", "0.3", "--stand", "0.5", "--duration", "1", "--log", path],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        fail(f"quadctl sim: {r.stderr}")
    s = json.loads(r.stdout)
    counts = check(path, s["control_ticks"], s["log"]["dropped"], link=False)
    print(f"check_mcap: sim: {s['control_ticks']} ticks, {sum(counts.values())} messages on {len(counts)} channels: ok")


def run_bridge(quadctl, out):
    path = os.path.join(out, "bridge.mcap")
    emu = subprocess.Popen(
        [quadctl, "emulate", "--pty", "--duration", "30", "--watchdog-ms", "500"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        first = emu.stdout.readline().strip()
        if not first.startswith("PTY "):
            fail(f"the emulator printed '{first}', not its PTY")
        b = subprocess.run(
            [quadctl, "bridge", "--port", first[4:], "--vx", "0.3", "--stand", "1", "--duration", "1",
             "--max-missed", "40", "--log", path],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        # Closing its stdin ends the emulator (its own handle, never a name).
        emu.stdin.close()
        try:
            emu.wait(timeout=10)
        except subprocess.TimeoutExpired:
            emu.kill()
            emu.wait()
    if not b.stdout.strip():
        fail(f"quadctl bridge printed no summary: {b.stderr}")
    s = json.loads(b.stdout.strip().splitlines()[-1])
    counts = check(path, s["ticks"], s["log"]["dropped"], link=True)
    print(f"check_mcap: bridge: {s['ticks']} ticks ({s['exit']}), {sum(counts.values())} messages on {len(counts)} channels: ok")


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quadctl", required=True)
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as out:
        run_sim(a.quadctl, out)
        run_bridge(a.quadctl, out)


if __name__ == "__main__":
    main()
