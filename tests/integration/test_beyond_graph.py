"""Attack models beyond the paper and the online monitor, through the real node graph.

Each model runs as real processes over DDS; the recorded MCAP, read with rosbags and with
mcap-ros2-support, must equal the reference simulator (and its offline monitor) bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import rsw

from integration.readers import FIELDS, read_mcap_ros2, read_rosbags
from integration.test_graph import arrays
from rsw_core import monitor, scenario
from rsw_core.simulate import monitor_run, simulate

STEPS = 200
P2 = [[[1.0, 0.0], [0.0, 1.0]], [[2.0, 0.3], [0.3, 1.0]]]
MODELS: dict[str, tuple[str, dict[str, Any]]] = {
    "gilbert_elliott": ("example3", {"dos": {"model": "gilbert_elliott", "burst": 5.0}}),
    "budgeted": ("example3", {"dos": {"model": "budgeted", "window": 20, "max_intervals": 1, "max_steps": 5,
                                      "length": 5}}),
    "replay": ("example3", {"alpha_bar": 0.0, "deception": {"model": "replay", "record_from": 0, "window": 30,
                                                            "start": 60, "duration": 80}}),
    "adaptive": ("example3", {"generator": "adaptive"}),
    "budgeted-mixed": ("example2", {"dos": {"model": "budgeted", "window": 12, "max_intervals": 1,
                                            "max_steps": 4, "length": 4}}),
}


def write_scenario(tmp_path: Path, base: str, attack: dict[str, Any], **top: Any) -> Path:
    data = scenario.load(base).to_dict()
    data["attack"].update(attack)
    data["controller"]["P"] = P2
    data["steps"] = STEPS
    data.update(top)
    scenario.from_dict(data)
    path = tmp_path / f"{base}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def monitor_rows(msgs: dict[str, list[dict[str, Any]]]) -> dict[str, np.ndarray]:
    rows = sorted((m for m in msgs["/rsw/monitor/status"] if m["frame_id"] == "rsw"), key=lambda m: m["k"])
    return {f: np.array([m[f] for m in rows]) for f in FIELDS["/rsw/monitor/status"]}


@pytest.mark.parametrize("model", sorted(MODELS))
def test_attack_model_in_graph_equals_simulator(tmp_path: Path, model: str) -> None:
    base, attack = MODELS[model]
    path = write_scenario(tmp_path, base, attack)
    out = tmp_path / "run.mcap"
    res = rsw("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    sc = scenario.load(str(path))
    ref = simulate(sc, runs=3)
    mon = monitor_run(sc, ref)
    for msgs in (read_rosbags(out), read_mcap_ros2(out)[0]):
        got = arrays(msgs)
        for f in ("x", "u", "sigma", "sigma_bar", "alpha", "beta"):
            assert np.array_equal(got[f], getattr(ref, f)[0]), f
        ev = sorted(msgs["/rsw/attacker/events"], key=lambda m: m["k"])
        for k, m in enumerate(ev):  # the per-step ground truth: x_a recorded where deception was attempted
            assert (m["x_a"] != []) == bool(ref.alpha[0, k])
            if m["x_a"]:
                assert np.array_equal(m["x_a"], ref.x_a[0, k])
        rows = monitor_rows(msgs)
        assert len(rows["k"]) == STEPS
        for f, v in rows.items():
            if f != "k":
                assert np.array_equal(v, mon[f][0], equal_nan=True), f
    # the scenario, model included, travels in the file
    meta = read_mcap_ros2(out)[1]
    recorded = yaml.safe_load(meta["rsw_run"]["scenario"])
    assert recorded["attack"] == sc.to_dict()["attack"]
    if model == "budgeted":
        assert ref.beta[0].any() and np.all(np.convolve(ref.beta[0], np.ones(20), "valid") <= 5)
    if model == "replay":
        assert np.array_equal(np.flatnonzero(got["alpha"]), np.arange(60, 140))


def test_monitor_raises_the_alarm_when_the_true_rate_exceeds_the_design_rate(tmp_path: Path) -> None:
    """True beta 0.35 against a controller designed for 0.13: the DoS alarm is raised and recorded."""
    path = write_scenario(tmp_path, "example3", {"beta_bar": 0.35},
                          design={"rho_s": 0.1, "rho_u": 0.4, "mu": 1.1, "alpha_bar": 0.13, "beta_bar": 0.13})
    out = tmp_path / "alarm.mcap"
    res = rsw("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    msgs = read_rosbags(out)
    raised = [m for m in msgs["/rsw/monitor/alarm"] if m["raised"] and m["kind"] == monitor.ALARM_DOS]
    assert raised, "no DoS alarm"
    first = raised[0]
    assert first["low"] > 0.13 and first["design"] == 0.13 and first["low"] <= first["estimate"] <= first["high"]
    rows = monitor_rows(msgs)
    assert rows["alarm"][first["k"]] & monitor.ALARM_DOS
    assert np.all(rows["alarm"][: first["k"]] & monitor.ALARM_DOS == 0)
    res = rsw("inspect", str(out), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    m = summary["monitor"]
    assert m["alarms"][0]["kind"] == "dos_rate" and m["alarms"][0]["k"] == first["k"]
    assert m["dos_ci95"][0] <= m["dos_rate"] <= m["dos_ci95"][1]
    text = rsw("inspect", str(out)).stdout
    assert f"dos_rate first at k={first['k']}" in text


def test_replay_beyond_the_bound_sets_the_bound_alarm(tmp_path: Path) -> None:
    """Replaying the transient (||x|| about 1.4 > gamma = 0.13) is flagged and exceeds the bound."""
    base, attack = MODELS["replay"]
    path = write_scenario(tmp_path, base, {**attack, "beta_bar": 0.0})
    out = tmp_path / "replay.mcap"
    assert rsw("run", str(path), "--out", str(out)).returncode == 0
    msgs = read_rosbags(out)
    kinds = {(m["kind"], m["raised"]) for m in msgs["/rsw/monitor/alarm"]}
    assert (monitor.ALARM_BOUND, True) in kinds
    rows = monitor_rows(msgs)
    assert rows["verdict"][60] == monitor.VERDICT_FLAGGED and rows["verdict"][59] == monitor.VERDICT_CONSISTENT


def test_monitor_estimates_converge_to_the_true_rates_over_a_long_graph_run(tmp_path: Path) -> None:
    """4,000 steps through the graph: the recorded 95% intervals contain the true Bernoulli rates."""
    path = write_scenario(tmp_path, "example3", {"alpha_bar": 0.2, "beta_bar": 0.15})
    data = yaml.safe_load(path.read_text())
    data["steps"] = 4000
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "long.mcap"
    res = rsw("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    summary = json.loads(rsw("inspect", str(out), "--json").stdout)
    m = summary["monitor"]
    assert summary["complete"] and m["k"] == 3999
    assert m["dos_ci95"][0] <= 0.15 <= m["dos_ci95"][1] and abs(m["dos_rate"] - 0.15) < 0.02
    assert m["deception_ci95"][0] <= 0.2 <= m["deception_ci95"][1] and abs(m["deception_rate"] - 0.2) < 0.03
    assert m["tested"] > 2000 and m["beyond_bound"] == 0
    # the design rates are the attack's own here, so no alarm on the long-run estimates at the end
    assert "dos_rate" not in m["alarm_now"] and "deception_rate" not in m["alarm_now"]
