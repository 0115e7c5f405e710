"""Local delivery in the --in-process composition (rsw_graph.local, issue 15), with real DDS beside it.

The nodes of one process hand each other their own messages directly; DDS carries a message as
well only when the graph shows a reader outside the process. A reader on the domain must still
see the loop, the run must still equal the simulator, and the DDS echoes its own subscriptions
get must not be recorded twice.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import rclpy
from conftest import ROOT, RSW
from rclpy.task import Future

from integration.procs import free_domain
from integration.readers import read_mcap_ros2
from integration.test_graph import arrays
from rsw_analysis import inspect_run
from rsw_bringup import launcher
from rsw_core import scenario
from rsw_core.simulate import simulate
from rsw_graph import local, spin
from rsw_graph.exits import EXIT_ERROR

WATCHER = Path(__file__).with_name("watcher.py")
# Long enough that the watcher's discovery (which the run does not wait for) is a small part of it: at
# 400 steps a faster in-process loop once ended 65 steps after the watcher had matched (issue 15).
STEPS = 3000
MIN_SEEN = 500  # states the watcher must have had, so "every one from its first, in order" says something


def test_a_reader_on_the_domain_sees_an_in_process_loop_that_still_equals_the_simulator(tmp_path: Path) -> None:
    dom = free_domain()
    watcher = subprocess.Popen([sys.executable, str(WATCHER), "--last", str(STEPS), "--seconds", "90"],
                               env=launcher.ros_env(dom), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert watcher.stdout is not None and watcher.stdout.readline().strip() == "ready"
        out = tmp_path / "inproc.mcap"
        res = subprocess.run([str(RSW), "run", "example1", "--in-process", "--steps", str(STEPS), "--out", str(out),
                              "--json", "--domain-id", str(dom)], capture_output=True, text=True, cwd=ROOT,
                             timeout=180)
        assert res.returncode == 0, res.stderr
        got, _ = watcher.communicate(timeout=120)
    finally:
        watcher.kill()
        watcher.wait()
    lines = got.splitlines()
    ks = [int(line.split()[1]) for line in lines if line.startswith("k ")]
    clocks = int(next(line for line in lines if line.startswith("clocks")).split()[1])
    # The run's writers wait for no foreign reader: the watcher matches them during discovery, so it may
    # miss the first steps, and a watcher slowed by load may lose the last ones when the run exits (beside
    # a loop of runs it once stopped at k = 2612 of 3000). In between it gets every state once, in order.
    assert ks and ks == list(range(ks[0], ks[-1] + 1)), ks[:5]
    assert len(ks) >= MIN_SEEN and clocks >= MIN_SEEN, (len(ks), ks[0], ks[-1], clocks)
    msgs, meta, _ = read_mcap_ros2(out)
    assert json.loads(meta["rsw_result"]["complete"]) is True
    s = inspect_run.inspect(out)
    counts = s["topics"]
    assert counts["/rsw/plant/state"] == STEPS + 1 and counts["/rsw/plant/control"] == STEPS  # no echo twice
    assert counts["/clock"] == STEPS + 1 and counts["/rsw/monitor/status"] == STEPS
    # A reader publishes on no loop topic (its node's /rosout publisher may be listed: it is one).
    assert not [t for t in (*s["foreign_messages"], *s["foreign_publishers"]) if t.startswith("/rsw/")]
    ref = simulate(scenario.load("example1").with_overrides(steps=STEPS), runs=1)
    a = arrays(msgs)
    assert np.array_equal(a["x"], ref.x[0]) and np.array_equal(a["u"], ref.u[0])
    assert np.array_equal(a["alpha"], ref.alpha[0]) and np.array_equal(a["beta"], ref.beta[0])


def test_an_error_under_a_local_delivery_fails_the_process_with_its_message(capfd: object) -> None:
    """A raising task would crash rclpy 7.1.6's EventsExecutor; the bus keeps the error and spin.run
    reports it as the node's failure (exit 1), as it does for a callback DDS delivered."""

    class Boom(RuntimeError):
        pass

    def factory(done: Future) -> rclpy.node.Node:
        node = rclpy.create_node("rsw_local_probe", namespace="/rsw_local_probe")

        def bad(_plain: bytes, _msg: object) -> None:
            raise Boom("raised in a local reader")

        r = local.BUS.reader("/rsw_local_probe/t", bad)
        assert r is not None
        local.BUS.post([r], b"", None)
        return node

    code = spin.run([factory], ["probe"], label="probe", where="probe")
    assert code == EXIT_ERROR
    err = capfd.readouterr().err  # type: ignore[attr-defined]
    assert "raised in a local reader" in err and "Boom" in err
    assert local.BUS.readers("/rsw_local_probe/t") == []  # detached after the run
