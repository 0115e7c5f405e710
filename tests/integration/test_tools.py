"""Run tools for real: inspect, recover, plot and graph Monte Carlo on recorded runs."""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import ROOT, rsw

from integration.readers import read_mcap_ros2, read_rosbags
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 2000  # several MCAP chunks, so a cut file keeps some
PSI = 0.05


def tools(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """The tools' command line (`python -m rsw_cli.tools_cli`, what `rsw inspect|...` dispatches to)."""
    return subprocess.run([sys.executable, "-m", "rsw_cli.tools_cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def inspect_json(path: Path) -> dict[str, Any]:
    res = tools("inspect", str(path), "--json")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    return json.loads(res.stdout)


def killed_run(tmp: Path, sc: scenario.Scenario, after_s: float) -> Path:
    """A recorder SIGKILLed mid-run: the file has no summary or footer."""
    from rsw_bringup import launcher

    out = tmp / "killed.mcap"
    with tempfile.TemporaryDirectory(prefix="rsw-kill-") as work, launcher.domain_lease() as dom:
        w = Path(work)
        (w / "scenario.yaml").write_text(sc.to_yaml())
        (w / "params.yaml").write_text(
            "/**:\n  ros__parameters:\n"
            f"    scenario_file: '{w / 'scenario.yaml'}'\n    output: '{out}'\n    run_id: 'killed000001'\n"
            "    run_index: 0\n    record: true\n")
        env = launcher.ros_env(dom)
        env["ROS_LOG_DIR"] = str(w / "log")
        proc = subprocess.Popen([sys.executable, "-m", "rsw_bringup.host", "plant,attacker,controller,recorder",
                                 "--ros-args", "--params-file", str(w / "params.yaml")], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            # Wait for recorded progress (a flushed chunk), not a fixed time: on a loaded machine
            # the process may take seconds just to start; then give it after_s more.
            deadline = time.monotonic() + 60
            while (not out.exists() or out.stat().st_size < 300_000) and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(min(after_s, 0.5))
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return out


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("tools")
    data = scenario.load("example3").to_dict()
    data["stated"]["psi"] = PSI
    data["name"] = "psi_known"
    (tmp / "sc.yaml").write_text(yaml.safe_dump(data))
    full = tmp / "full.mcap"
    res = rsw("run", str(tmp / "sc.yaml"), "--steps", str(STEPS), "--out", str(full), "--in-process", "--json")
    assert res.returncode == 0, res.stderr
    cut = tmp / "cut.mcap"
    raw = full.read_bytes()
    cut.write_bytes(raw[: int(len(raw) * 0.6)])
    long_sc = scenario.from_dict(data).with_overrides(steps=50_000)  # far more than 2.5 s of steps
    return {"full": full, "cut": cut, "killed": killed_run(tmp, long_sc, 2.5), "yaml": tmp / "sc.yaml", "tmp": tmp}


def test_inspect_complete_run_matches_independent_reader(files: dict[str, Path]) -> None:
    s = inspect_json(files["full"])
    msgs, meta, summary = read_mcap_ros2(files["full"])
    counts = {ch.topic: summary.statistics.channel_message_counts.get(cid, 0) for cid, ch in summary.channels.items()}
    assert s["topics"] == counts
    assert s["topics"]["/rsw/plant/state"] == STEPS + 1 and s["topics"]["/rsw/plant/control"] == STEPS
    ev = msgs["/rsw/attacker/events"]
    assert s["deception_steps"] == sum(1 for e in ev if e["deception"] and not e["dos"]) > 0
    assert s["dos_steps"] == sum(1 for e in ev if e["dos"]) > 0
    st = sorted(msgs["/rsw/plant/state"], key=lambda m: m["k"])
    ctl = {m["k"]: m for m in msgs["/rsw/plant/control"]}
    assert s["async_steps"] == sum(1 for m in st if m["k"] in ctl and ctl[m["k"]]["controller_mode"] != m["mode"])
    assert s["mode_switches"] == sum(1 for a, b in itertools.pairwise(st) if a["mode"] != b["mode"]) > 0
    x = np.array([m["x"] for m in st])
    assert s["final_norm"] == pytest.approx(float(np.linalg.norm(x[-1])), rel=1e-12)
    q = x[len(x) - len(x) // 4:]
    assert s["tail_ms"] == pytest.approx(float((q * q).sum(axis=1).mean()), rel=1e-12)
    assert (s["scenario"], s["seed"], s["law"]) == ("psi_known", 1, "time")
    assert s["steps"] == s["planned_steps"] == STEPS
    assert s["psi"] == PSI and s["strategy_changes"] == 0
    assert s["complete"] is True and s["truncated"] is False
    assert json.loads(meta["rsw_result"]["complete"]) is True
    # No peer on the domain: no foreign message, and none of the run's own publishers (named late by
    # discovery, or gone before the recorder's last look) taken for another's.
    assert s["foreign_messages"] == {} and s["foreign_publishers"] == {}
    human = tools("inspect", str(files["full"]))
    assert human.returncode == 0 and "complete" in human.stdout and "psi_known" in human.stdout


@pytest.mark.parametrize("key", ["cut", "killed"])
def test_truncated_file_is_reported_not_raised(files: dict[str, Path], key: str) -> None:
    s = inspect_json(files[key])
    assert s["truncated"] is True and s["complete"] is False
    assert s["has_rsw_run"] is True
    assert 0 < s["steps"] < s["planned_steps"], "the complete chunks before the cut are read"
    # a step counts when every per-step topic has it (the monitor's status comes last)
    per_step = ("/rsw/controller/measurement", "/rsw/plant/control", "/rsw/attacker/events", "/rsw/monitor/status")
    assert s["steps"] == min(s["topics"][t] for t in per_step)


@pytest.mark.parametrize("key", ["cut", "killed"])
def test_recover_gives_a_file_both_readers_open(files: dict[str, Path], key: str) -> None:
    before = inspect_json(files[key])
    out = files["tmp"] / f"{key}-recovered.mcap"
    res = tools("recover", str(files[key]), str(out))
    assert res.returncode == 0, res.stderr
    a = read_rosbags(out)
    b, meta, summary = read_mcap_ros2(out)
    for topic, n in before["topics"].items():
        if topic in a:
            assert len(a[topic]) == len(b[topic]) == n, topic
    assert json.loads(meta["rsw_result"]["complete"]) is False and json.loads(meta["rsw_result"]["recovered"]) is True
    assert json.loads(meta["rsw_run"]["steps"]) == before["planned_steps"]
    for ch in summary.channels.values():
        assert "offered_qos_profiles" in ch.metadata
        assert summary.schemas[ch.schema_id].encoding == "ros2msg"
    after = inspect_json(out)
    assert after["truncated"] is False and after["complete"] is False
    assert after["steps"] == before["steps"] and after["deception_steps"] == before["deception_steps"]
    # the kept states are the simulator's, bit for bit
    sc = scenario.load(str(files["yaml"]))
    ref = simulate(sc.with_overrides(steps=before["planned_steps"]))  # draws depend on the horizon
    x = np.array([m["x"] for m in sorted(b["/rsw/plant/state"], key=lambda m: m["k"])])
    assert np.array_equal(x, ref.x[0][: len(x)])


def test_bad_input_exits_2_without_traceback(files: dict[str, Path], tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    for args in (("inspect", str(tmp_path / "missing.mcap")), ("inspect", str(junk)), ("plot", str(junk)),
                 ("recover", str(junk), str(tmp_path / "o.mcap")),
                 ("recover", str(files["full"]), str(tmp_path / "o.mcap")),  # intact: nothing to recover
                 ("mc", "no_such_scenario", "--runs", "2")):
        res = tools(*args)
        assert res.returncode == 2, (args, res.stderr)
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_plot_writes_pngs(files: dict[str, Path], tmp_path: Path) -> None:
    for key in ("full", "killed"):
        res = tools("plot", str(files[key]), "--out", str(tmp_path / key))
        assert res.returncode == 0, res.stderr
        pngs = [Path(p) for p in res.stdout.split()]
        assert len(pngs) == 4 and pngs[-1].name.endswith("-monitor.png")  # modes, norm, states, monitor
        for p in pngs:
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_graph_monte_carlo_equals_simulator(tmp_path: Path) -> None:
    out = tmp_path / "mc"
    res = tools("mc", "example1", "--runs", "3", "--steps", "200", "--parallel", "2", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    sc = scenario.load("example1").with_overrides(steps=200)
    ref = simulate(sc, runs=3)
    for r in range(3):
        msgs = read_mcap_ros2(out / f"run-{r:04d}.mcap")[0]
        st = sorted(msgs["/rsw/plant/state"], key=lambda m: m["k"])
        ev = sorted(msgs["/rsw/attacker/events"], key=lambda m: m["k"])
        assert np.array_equal(np.array([m["x"] for m in st]), ref.x[r]), f"run {r}"
        assert np.array_equal(np.array([m["dos"] for m in ev]), ref.beta[r])
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["ms_x"] == ref.ms_x.tolist() and agg["chi"] == ref.chi.tolist()
    assert agg["all_equal_simulator"] is True and agg["failed"] == []
    assert (out / "aggregate.csv").read_text().startswith("k,t_s,ms_x,chi\n")
    assert (out / "mc.png").stat().st_size > 10_000
    shutil.rmtree(out)
