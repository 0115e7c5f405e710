"""Several hosts: plant, attacker (+ recorder) and controller in three network namespaces.

The namespaces are joined by veth pairs to a bridge in a fourth namespace; every address is
created by the test inside those namespaces, and everything is removed afterwards. Data goes
over UDPv4 (FASTDDS_BUILTIN_TRANSPORTS), so the run really crosses the virtual network.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from integration import netns
from integration.readers import read_rosbags
from integration.test_graph import arrays
from rsw_bringup import launcher
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 200


@pytest.fixture
def hosts() -> Iterator[dict[str, str]]:
    try:
        with netns.hosts(["plant", "attacker+recorder", "controller"], subnet=7) as made:
            yield {role: ns for role, (ns, _addr) in made.items()}
    except netns.Forbidden as exc:
        pytest.skip(f"this machine forbids network namespaces ({exc})")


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
