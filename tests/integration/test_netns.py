"""Several hosts: plant, attacker (+ recorder) and controller in three network namespaces.

The namespaces are joined by veth pairs to a bridge in a fourth namespace; every address is
created by the test inside those namespaces, and everything is removed afterwards. Data goes
over UDPv4 (FASTDDS_BUILTIN_TRANSPORTS), so the run really crosses the virtual network.
"""

from __future__ import annotations

import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from integration.readers import read_rosbags
from integration.test_graph import arrays
from rsw_bringup import launcher
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 200


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def hosts() -> Iterator[dict[str, str]]:
    tag = uuid.uuid4().hex[:5]
    bridge_ns = f"rswbr{tag}"
    names = {"plant": f"rswh1{tag}", "attacker+recorder": f"rswh2{tag}", "controller": f"rswh3{tag}"}
    try:
        ip("netns", "add", bridge_ns)
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        pytest.skip(f"this machine forbids network namespaces (ip netns add failed: {exc})")
    made = [bridge_ns]
    try:
        ip("-n", bridge_ns, "link", "add", "br0", "type", "bridge")
        ip("-n", bridge_ns, "link", "set", "br0", "up")
        for i, ns in enumerate(names.values(), start=1):
            ip("netns", "add", ns)
            made.append(ns)
            ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}", "netns", bridge_ns)
            ip("-n", bridge_ns, "link", "set", f"p{i}", "master", "br0")
            ip("-n", bridge_ns, "link", "set", f"p{i}", "up")
            ip("-n", ns, "addr", "add", f"10.231.7.{i}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")  # discovery multicast
        yield names
    finally:
        for ns in reversed(made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_graph_across_three_namespaces_equals_single_host(hosts: dict[str, str], tmp_path: Path) -> None:
    sc = scenario.load("example1").with_overrides(steps=STEPS)
    out = tmp_path / "netns.mcap"
    wrap = {group: ["ip", "netns", "exec", ns] for group, ns in hosts.items()}
    launcher.run(sc, out, layout="hosts", discovery="subnet", wrap=wrap, timeout_s=120,
                 extra_env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"})
    got = arrays(read_rosbags(out))
    ref = simulate(sc, runs=1)
    assert np.array_equal(got["x"], ref.x[0]) and np.array_equal(got["u"], ref.u[0])
    assert np.array_equal(got["beta"], ref.beta[0])


def test_localhost_discovery_does_not_cross_namespaces(hosts: dict[str, str], tmp_path: Path) -> None:
    sc = scenario.load("example1").with_overrides(steps=20)
    wrap = {group: ["ip", "netns", "exec", ns] for group, ns in hosts.items()}
    with pytest.raises(launcher.RunError, match="did not complete"):
        launcher.run(sc, tmp_path / "blocked.mcap", layout="hosts", discovery="localhost", wrap=wrap,
                     timeout_s=8, extra_env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"})
