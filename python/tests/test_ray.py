"""The gait search over a Ray cluster on this machine (127.0.0.1): a head that
runs no task and two one-CPU worker nodes, each a `ray start --block` process
of its own. One worker node's raylet is killed mid-search; every variant must
still get exactly one line in the results file, and the ranking must be the
single-machine run's with the same seed. Ray is stopped by killing the
processes this test started."""
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time

import pytest

ray = pytest.importorskip("ray")

import quadcore  # noqa: E402
from quadcore import ray_search  # noqa: E402

from test_search import SEARCH  # noqa: E402

RAY = os.path.join(os.path.dirname(sys.executable), "ray")
# Generous: the machine may have two cores shared with a build.
START_TIMEOUT = 180.0


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def node_ports():
    """Explicit ports for a node's servers: two nodes started on one machine
    could otherwise pick the same one and one of them dies at bind."""
    names = [
        "--node-manager-port",
        "--object-manager-port",
        "--metrics-export-port",
        "--dashboard-agent-listen-port",
        "--dashboard-agent-grpc-port",
        "--runtime-env-agent-port",
    ]
    ports = {}
    while len(set(ports.values())) < len(names):
        ports = {n: free_port() for n in names}
    args = []
    for n, p in ports.items():
        args += [n, str(p)]
    return args, ports["--node-manager-port"]


def children(pid):
    """The processes whose parent is `pid` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        # The command name is in parentheses and may hold spaces.
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
        if ppid == pid:
            out.append((int(entry), name))
    return out


def running(pid):
    """Whether `pid` is a live process (not gone, not a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


class Cluster:
    def __init__(self, tmp):
        self.tmp = tmp
        self.procs = []
        self.port = free_port()
        self.env = dict(
            os.environ,
            RAY_USAGE_STATS_ENABLED="0",
            # Ray's token authentication, with a token of this test's own
            # (not written to the home folder).
            RAY_AUTH_TOKEN=secrets.token_hex(32),
        )
        self.workers = {}  # node manager port -> Popen
        self.killed = []

    def start(self, args, log):
        p = subprocess.Popen(
            [RAY, "start", "--block", "--disable-usage-stats", "--node-ip-address", "127.0.0.1",
             "--object-store-memory", str(100 * 1024 * 1024)] + args,
            stdout=open(os.path.join(self.tmp, log), "w"),
            stderr=subprocess.STDOUT,
            env=self.env,
            # Its own process group, so that it and what it started can be
            # stopped together.
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def alive_cpus(self):
        return sum(n["Resources"].get("CPU", 0) for n in ray.nodes() if n["Alive"])

    def up(self, workers=2):
        head_ports, _ = node_ports()
        self.start(
            ["--head", "--port", str(self.port), "--num-cpus", "0", "--include-dashboard", "false",
             "--dashboard-port", str(free_port()), "--temp-dir", os.path.join(self.tmp, "ray")] + head_ports,
            "head.log",
        )
        deadline = time.monotonic() + START_TIMEOUT
        for k in range(workers):
            ports, manager = node_ports()
            # One at a time: each waits for the head (and the one before).
            self.workers[manager] = self.start(
                ["--address", f"127.0.0.1:{self.port}", "--num-cpus", "1"] + ports, f"worker{k}.log"
            )
            if k == 0:
                self.connect(deadline)
            while self.alive_cpus() < k + 1:
                assert time.monotonic() < deadline, "the Ray worker nodes did not come up"
                self.check_running()
                time.sleep(0.5)

    def connect(self, deadline):
        os.environ.update(RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_TOKEN=self.env["RAY_AUTH_TOKEN"])
        while True:
            self.check_running()
            try:
                ray.init(address=f"127.0.0.1:{self.port}", log_to_driver=False)
                return
            except (ConnectionError, RuntimeError):
                assert time.monotonic() < deadline, "the Ray head did not come up"
                time.sleep(1.0)

    def check_running(self):
        for p in self.procs:
            if p.poll() is not None and p not in self.killed:
                logs = "\n".join(open(os.path.join(self.tmp, f)).read()[-2000:] for f in os.listdir(self.tmp) if f.endswith(".log"))
                raise AssertionError(f"a Ray node exited ({p.args}):\n{logs}")

    def kill_busy_worker_node(self):
        """SIGKILL the raylet of a worker node (not the driver's) while it
        runs a task, so that a task is lost with it. Returns the raylet's PID."""
        from ray._private.state import available_resources_per_node

        driver_node = ray.get_runtime_context().get_node_id()
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            free = available_resources_per_node()
            for n in ray.nodes():
                port = n.get("NodeManagerPort")
                busy = free.get(n["NodeID"], {}).get("CPU", 0.0) < 1.0
                if n["Alive"] and n["NodeID"] != driver_node and port in self.workers and busy:
                    proc = self.workers[port]
                    raylets = [pid for pid, name in children(proc.pid) if name == "raylet"]
                    assert raylets, "no raylet under the worker's ray start"
                    os.kill(raylets[0], signal.SIGKILL)
                    self.killed = [proc]
                    return raylets[0]
            time.sleep(0.05)
        raise AssertionError("no worker node was running a task")

    def down(self):
        if ray.is_initialized():
            ray.shutdown()
        # The workers first, then the head, each `ray start` on its own: it
        # stops its node's processes in a second or two (signalled all at
        # once, a node waits half a minute for the others).
        for p in reversed(self.procs):
            if p.poll() is None:
                # A node whose raylet was killed no longer stops on SIGTERM.
                if p in self.killed:
                    os.killpg(p.pid, signal.SIGKILL)
                else:
                    os.kill(p.pid, signal.SIGTERM)
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    pass
            # Whatever the node left behind, in its process group.
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(str(tmp_path_factory.mktemp("ray")))
    try:
        c.up()
        yield c
    finally:
        c.down()


@pytest.fixture(scope="module")
def local_ranking(tmp_path_factory):
    return quadcore.search("trot", 0.5, threads=2, **SEARCH).ranking()


def lines_of(path):
    with open(path) as f:
        return f.read().splitlines()


def test_a_search_over_ray_survives_a_lost_node(cluster, local_ranking, tmp_path):
    out = tmp_path / "ray.jsonl"
    seen = []
    killed = []

    def on_result(r):
        seen.append(r["id"])
        # Mid-search: the first generation's first result is in, the others
        # are running on both worker nodes.
        if len(seen) == 1:
            killed.append(cluster.kill_busy_worker_node())

    s = ray_search.search("trot", 0.5, out=out, on_result=on_result, **SEARCH)
    assert killed, "no node was killed"
    assert not running(killed[0])
    assert s.finished and sorted(seen) == list(range(SEARCH["budget"]))
    lines = lines_of(out)
    ids = [json.loads(line)["id"] for line in lines[1:]]
    assert sorted(ids) == list(range(SEARCH["budget"])), "every variant exactly once"
    assert s.ranking() == local_ranking

    # Resumed from three of its lines, the rest is evaluated on the cluster
    # and the file ends the same.
    partial = tmp_path / "partial.jsonl"
    partial.write_text("\n".join(lines[:4]) + "\n")
    again = []
    resumed = ray_search.search("trot", 0.5, out=partial, on_result=lambda r: again.append(r["id"]), **SEARCH)
    assert sorted(again) == sorted(set(range(SEARCH["budget"])) - {json.loads(x)["id"] for x in lines[1:4]})
    assert resumed.ranking() == local_ranking
    assert sorted(lines_of(partial)[1:]) == sorted(lines[1:])
