"""Hostile peers on the run's domain (issue 21): a real rogue process next to a real run.

Each test starts a run on a free domain id and a rogue (tests/integration/rogue_peers.py) on
the same domain, localhost only, bounded in time; the run must complete, equal the simulator,
and the file must show the rogue's traffic for what it is.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, RSW
from mcap.reader import make_reader

from integration.procs import free_domain
from integration.readers import read_mcap_ros2
from integration.test_graph import arrays
from rsw_analysis import inspect_run
from rsw_bringup import launcher
from rsw_core import scenario
from rsw_core.simulate import simulate

ROGUE = Path(__file__).with_name("rogue_peers.py")
# The rogue's participant never expires (the default lease, 20 s, would let the writers drop a
# stopped reader on their own, which a hostile peer can switch off).
IMMORTAL = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rogue" is_default_profile="true"><rtps><builtin><discovery_config>
    <leaseDuration><sec>DURATION_INFINITY</sec></leaseDuration>
  </discovery_config></builtin></rtps></participant>
</profiles>
"""


def rogue_env(dom: int, tmp: Path) -> dict[str, str]:
    env = launcher.ros_env(dom)
    profile = tmp / "rogue-fastdds.xml"
    profile.write_text(IMMORTAL)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def start(out: Path, dom: int, steps: int) -> subprocess.Popen[str]:
    return subprocess.Popen([str(RSW), "run", "example3", "--steps", str(steps), "--out", str(out), "--json",
                             "--domain-id", str(dom)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)


def equals_simulator(out: Path, steps: int) -> None:
    msgs, meta, _ = read_mcap_ros2(out)
    got = arrays(msgs)
    ref = simulate(scenario.load("example3").with_overrides(steps=steps), runs=1)
    assert np.array_equal(got["x"], ref.x[0]) and np.array_equal(got["u"], ref.u[0]), "the run differs"
    assert json.loads(meta["rsw_result"]["complete"]) is True


def test_a_stalled_foreign_reader_neither_kills_nor_blocks_the_loop(tmp_path: Path) -> None:
    """A RELIABLE/KEEP_ALL subscriber that stops acknowledging (SIGSTOP) past the writers' history."""
    # Before issue 21 the plant died at k = 5,000 (KEEP_ALL's 5,000 samples); RSW_STALL_STEPS=8000
    # shows that. 1,500 steps are past the writers' KEEP_LAST depth (1,000): they overwrite, never wait.
    out, steps = tmp_path / "stall.mcap", int(os.environ.get("RSW_STALL_STEPS", "1500"))
    dom = free_domain()
    rogue = subprocess.Popen([sys.executable, str(ROGUE), "stall", "--seconds", "120"], env=rogue_env(dom, tmp_path),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = start(out, dom, steps)
    try:
        assert rogue.stdout is not None and rogue.stdout.readline().strip() == "matched"
        rogue.send_signal(signal.SIGSTOP)
        _, stderr = run.communicate(timeout=300)
    finally:
        rogue.send_signal(signal.SIGKILL)
        rogue.communicate(timeout=30)
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, stderr
    equals_simulator(out, steps)


def own_and_foreign(out: Path) -> tuple[dict[str, int], dict[str, int]]:
    """Messages per topic on the run's own channels and on the recorder's foreign ones (mcap's reader)."""
    own: dict[str, int] = {}
    foreign: dict[str, int] = {}
    with open(out, "rb") as f:
        for _s, ch, _m in make_reader(f).iter_messages():
            side = foreign if ch.metadata.get("rsw_origin") == "foreign" else own
            side[ch.topic] = side.get(ch.topic, 0) + 1
    return own, foreign


def test_forged_well_formed_traffic_is_told_apart_by_origin(tmp_path: Path) -> None:
    """frame_id "rsw", x = 0, counting down from k = N, and the current step too (the forgery race)."""
    # The rogue is up before the run starts and forges once it has seen x(20): started together, a
    # 1,500-step run once ended, beside a loop of runs, before any forgery arrived (issue 15's speed-up
    # shortened the run; the rogue's own start-up is what takes the time).
    out, steps = tmp_path / "forge.mcap", 3000
    dom = free_domain()
    rogue = subprocess.Popen([sys.executable, str(ROGUE), "forge", "--seconds", "5", "--steps", str(steps)],
                             env=launcher.ros_env(dom), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert rogue.stdout is not None and rogue.stdout.readline().strip() == "up"
        run = start(out, dom, steps)
        _, stderr = run.communicate(timeout=300)
        rogue_out, rogue_err = rogue.communicate(timeout=120)
    finally:
        rogue.kill()
        rogue.wait()
    assert run.returncode == 0, stderr
    assert "rogue sent" in rogue_out, rogue_err
    equals_simulator(out, steps)
    own, foreign = own_and_foreign(out)
    assert own["/rsw/plant/state"] == steps + 1 and own["/rsw/plant/control"] == steps
    assert foreign.get("/rsw/plant/control", 0) > 0 and foreign.get("/rsw/controller/measurement", 0) > 0
    s = inspect_run.inspect(out)
    ref = simulate(scenario.load("example3").with_overrides(steps=steps), runs=1)
    assert s["complete"] and s["steps"] == steps
    assert s["final_norm"] == float(np.linalg.norm(ref.x[0][-1]))
    assert s["foreign_messages"]["/rsw/plant/control"] >= foreign["/rsw/plant/control"]
    text = inspect_run.format_summary(s)
    assert "foreign:" in text
    # Who sent them, as far as the graph says (no per-message publisher id here): the rogue's node, on
    # each topic it forged, and none of the run's own nodes.
    for topic in ("/rsw/plant/control", "/rsw/controller/measurement", "/rsw/plant/state"):
        nodes = {p["node"] for p in s["foreign_publishers"].get(topic, [])}
        assert nodes == {"/rsw/rogue_peer"}, (topic, s["foreign_publishers"])
        assert f"other publishers on {topic}: /rsw/rogue_peer (gid " in text
    assert not any(p["node"].split("/")[-1].startswith("rsw_") for ps in s["foreign_publishers"].values() for p in ps)


def test_run_parameters_and_the_time_source_cannot_be_changed_from_outside(tmp_path: Path) -> None:
    out, steps = tmp_path / "params.mcap", 1500
    dom = free_domain()
    run = start(out, dom, steps)
    rogue = subprocess.run([sys.executable, str(ROGUE), "params", "--seconds", "60"], env=launcher.ros_env(dom),
                           capture_output=True, text=True, timeout=120)
    _, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr
    assert "results use_sim_time=False run_index=False" in rogue.stdout, rogue.stdout + rogue.stderr
    equals_simulator(out, steps)


def test_a_forged_start_gate_does_not_start_a_plant_that_is_alone(tmp_path: Path) -> None:
    """Issue 21 item 7: a plant started alone opened its gate in 0.3 s on names from a rogue. Now the
    plant's peers are held back (their processes only sleep), the rogue announces them by name, by
    name and run id (read from the plant's parameters), and with a made-up MAC, beside decoy
    endpoints on every loop topic: the plant never publishes x(0), the run ends at its start limit
    with a reason, and the plant counted the forged announcements as foreign."""
    dom = free_domain()
    sleeper = ["sh", "-c", "sleep 60", "held-back"]
    rogue = subprocess.Popen([sys.executable, str(ROGUE), "gate", "--seconds", "20"], env=rogue_env(dom, tmp_path),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with pytest.raises(launcher.RunError) as err:
            launcher.run(scenario.load("example3").with_overrides(steps=200), tmp_path / "gate.mcap",
                         domain_id=dom, start_timeout_s=12,
                         wrap={g: sleeper for g in ("attacker", "controller", "recorder")})
        out, errs = rogue.communicate(timeout=60)
    finally:
        if rogue.poll() is None:
            rogue.kill()
    assert "run_id ''" not in out and "run_id" in out, out + errs  # it did read the run id
    assert "plant never started" in out, out + errs
    assert "step 0" in str(err.value) or "start" in str(err.value), err.value
    plant_log = (launcher.logs_dir(tmp_path / "gate.mcap") / "plant.log").read_text()
    assert "foreign message(s) on /rsw/ready" in plant_log, plant_log[-2000:]
    assert "starting 200" not in plant_log


def test_decoy_endpoints_open_no_start_gate(tmp_path: Path) -> None:
    """Decoy subscribers and publishers on every loop topic, up before the run: the nodes' gates count
    only endpoints of the run's own participants (their hellos), so no node announces before its real
    peers matched, no step is lost, and runs complete and equal the simulator."""
    dom = free_domain()
    rogue = subprocess.Popen([sys.executable, str(ROGUE), "decoy", "--seconds", "120"], env=rogue_env(dom, tmp_path),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert rogue.stdout is not None and rogue.stdout.readline().strip() == "decoys up"
        for i in range(3):
            out, steps = tmp_path / f"decoy-{i}.mcap", 300
            run = start(out, dom, steps)
            _, stderr = run.communicate(timeout=120)
            assert run.returncode == 0, stderr
            equals_simulator(out, steps)
    finally:
        rogue.kill()
        rogue.wait(timeout=30)
