"""Two hosts on one machine: Linux network namespaces joined by a veth pair, TLS between them.

Host A holds the router, the world and robot/0; robots 1 and 2 are started by hand in host
B with only their own credentials (``evomas credentials``) and the run's CA. The test needs
root (``ip netns``), as CI has; without it, it is skipped with the reason.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from evomas.experiments import cli
from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
from tests.bus.two_hosts_world import SEED
from tests.experiments.swarm.test_swarm_actors import SETTINGS, swarm_specs

ROOT = Path(__file__).resolve().parents[2]
ADDRESS_A, ADDRESS_B, PORT = "10.77.0.1", "10.77.0.2", 7447
SNIFF = """
import socket, sys, time
s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(3))
s.bind((sys.argv[1], 0)); s.settimeout(0.2)
out, end = open(sys.argv[2], "wb", buffering=0), time.monotonic() + float(sys.argv[3])  # killed when the run ends
while time.monotonic() < end:
    try:
        out.write(s.recv(65535))
    except socket.timeout:
        pass
    except OSError:  # the link was cut
        break
"""

pytestmark = [pytest.mark.processes, pytest.mark.timeout(240),
              pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None,
                                 reason="needs root and iproute2 to create network namespaces")]


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def hosts():
    """Two namespaces ``a`` and ``b`` joined by a veth pair (removed afterwards, processes with them)."""
    tag = f"{os.getpid() % 100000}"
    a, b, veth_a, veth_b = f"evoA{tag}", f"evoB{tag}", f"vea{tag}", f"veb{tag}"
    ip("netns", "add", a)
    ip("netns", "add", b)
    try:
        ip("link", "add", veth_a, "type", "veth", "peer", "name", veth_b)
        ip("link", "set", veth_a, "netns", a)
        ip("link", "set", veth_b, "netns", b)
        for ns, dev, address in ((a, veth_a, ADDRESS_A), (b, veth_b, ADDRESS_B)):
            ip("-n", ns, "addr", "add", f"{address}/24", "dev", dev)
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        yield a, b, veth_b
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "pids", ns], capture_output=True)  # nothing may outlive its host
            pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in pids:
                subprocess.run(["kill", "-9", pid], capture_output=True)
            subprocess.run(["ip", "netns", "delete", ns], capture_output=True)


def in_ns(ns: str, *argv: str, **kw) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "EVOMAS_PASSWORD"}
    return subprocess.Popen(["ip", "netns", "exec", ns, *argv], cwd=ROOT, env=env, text=True, **kw)


def wait_for(path: Path, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.05)


def connected(ns: str, count: int, timeout: float = 60.0) -> None:
    """Wait until ``count`` TCP connections from namespace ``ns`` reach the router (however
    slowly a loaded machine starts the actors)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        table = subprocess.run(["ip", "netns", "exec", ns, "ss", "-tnH", "state", "established"], text=True,
                               capture_output=True).stdout
        if sum(f"{ADDRESS_A}:{PORT}" in line for line in table.splitlines()) >= count:
            return
        time.sleep(0.1)
    raise AssertionError(f"the actors of {ns} never connected")


def run_across(hosts, tmp_path: Path, ticks: int, cut_after_s: float | None = None) -> dict:
    a, b, veth_b = hosts
    run, recordings = f"two-{os.getpid()}", tmp_path / "rec"
    first = in_ns(a, sys.executable, "-m", "tests.bus.two_hosts_world", run, str(recordings),
                  f"tls/{ADDRESS_A}:{PORT}", str(ticks), str(tmp_path / "trace.npz"), stdout=subprocess.PIPE,
                  stderr=subprocess.PIPE)
    wait_for(recordings / run / "credentials")
    wait_for(recordings / run / "tls" / "router.pem")
    cred, ca = tmp_path / "b.cred", recordings / run / "tls" / "ca.pem"
    assert cli.main(["credentials", "robot/1", "robot/2", "--run", run, "--recordings", str(recordings),
                     "--out", str(cred)]) == 0
    # the whole run, however long a busy machine makes it (a 6 s capture once held under 5 kB of it)
    sniffer = in_ns(b, sys.executable, "-c", SNIFF, veth_b, str(tmp_path / "wire.bin"), "200")
    settings = {spec.name: json.dumps(spec.params) for spec in swarm_specs(3, SEED, ticks)[2]}
    remote = [in_ns(b, sys.executable, "-m", "evomas.experiments.cli", "actor", "robot", "--id", str(i), "--run", run,
                    "--connect", f"tls/{ADDRESS_A}:{PORT}", "--credentials", str(cred), "--ca", str(ca),
                    "--params", settings[f"robot/{i}"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
              for i in (1, 2)]
    cut_at = None
    try:
        if cut_after_s is not None:
            connected(b, 2)
            time.sleep(cut_after_s)
            cut_at = time.monotonic()
            # B's end loses its address (its packets stop, as when a host's network goes): taking the
            # veth down instead would take the carrier of A's end with it
            ip("-n", b, "addr", "flush", "dev", veth_b)
        out, err = first.communicate(timeout=180)
        assert first.returncode == 0, err[-2000:]
    finally:
        for p in [first, sniffer, *remote]:
            p.kill()
            p.wait(10)
    return {**json.loads(out.strip().splitlines()[-1]), "cut_at": cut_at, "wire": tmp_path / "wire.bin"}


def test_a_run_across_two_hosts_over_tls_equals_the_kernel_and_hides_its_keys(hosts, tmp_path):
    ticks = 3000
    got = run_across(hosts, tmp_path, ticks)
    assert got["summary"]["ticks"] == ticks and not got["summary"].get("deaths")
    actors, kernel = np.load(tmp_path / "trace.npz"), simulate(SETTINGS, [SEED], 3, ticks, KernelOptions(trace=True))
    np.testing.assert_array_equal(actors["pos"], np.array(kernel.trace["pos"]))
    np.testing.assert_array_equal(actors["chrom"], np.array(kernel.trace["chrom"]))
    wire = got["wire"].read_bytes()
    assert len(wire) > 50_000, "the capture must hold the run's traffic"
    for plain in (b"evo/", b"robot", b"sense", got["summary"]["run"].encode() if "run" in got["summary"] else b"two-"):
        assert plain not in wire, f"{plain!r} crossed the link in clear"


def test_cutting_the_link_kills_the_far_robots_within_the_lease_and_the_run_goes_on(hosts, tmp_path):
    got = run_across(hosts, tmp_path, ticks=20000, cut_after_s=2.0)
    far = {e["name"]: e["time"] for e in got["events"]
           if e["kind"] == "dead" and e["name"] in ("robot/1", "robot/2") and e["time"] > got["cut_at"]}
    assert set(far) == {"robot/1", "robot/2"}, got["events"]
    detection = max(far.values()) - got["cut_at"]
    print(f"link cut detected after {detection:.2f} s")
    assert 0 < detection < 3.0
    assert got["summary"]["ticks"] == 20000, "the run goes on with robot/0"
