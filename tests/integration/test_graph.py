"""The node graph for real: node processes over Fast DDS, MCAP read back by independent readers."""

from __future__ import annotations

import json
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import rsw

from integration.readers import read_mcap_ros2, read_rosbags
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 200


def run_graph(tmp: Path, name: str, spec: str, *extra: str) -> tuple[Path, dict[str, Any]]:
    out = tmp / f"{name}.mcap"
    res = rsw("run", spec, "--steps", str(STEPS), "--out", str(out), "--json", *extra)
    assert res.returncode == 0, res.stderr
    return out, json.loads(res.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("graph")
    free = scenario.load("example1").to_dict()
    free["attack"].update(alpha_bar=0.0, beta_bar=0.0)
    free["name"] = "attack_free"
    (tmp / "free.yaml").write_text(yaml.safe_dump(free))
    heavy = scenario.load("example3").to_dict()
    heavy["attack"].update(alpha_bar=0.3, beta_bar=0.35, generator="worst_case")
    heavy["name"] = "heavy"
    (tmp / "heavy.yaml").write_text(yaml.safe_dump(heavy))
    out = {}
    out["a"], _ = run_graph(tmp, "a", "example1")
    out["b"], _ = run_graph(tmp, "b", "example1")
    out["inproc"], _ = run_graph(tmp, "inproc", "example1", "--in-process")
    out["free"], _ = run_graph(tmp, "free", str(tmp / "free.yaml"))
    out["heavy"], _ = run_graph(tmp, "heavy", str(tmp / "heavy.yaml"), "--seed", "5")
    out["heavy_yaml"] = tmp / "heavy.yaml"
    out["free_yaml"] = tmp / "free.yaml"
    return out


def arrays(msgs: dict[str, list[dict[str, Any]]]) -> dict[str, np.ndarray]:
    """The loop's own messages (frame_id 'rsw', not on a channel the recorder marked foreign), in step order."""
    own = {t: [m for m in v if m["frame_id"] == "rsw" and m.get("origin") != "foreign"] for t, v in msgs.items()}
    st, ctl, ev = own["/rsw/plant/state"], own["/rsw/plant/control"], own["/rsw/attacker/events"]
    return {
        "x": np.array([m["x"] for m in sorted(st, key=lambda m: m["k"])]),
        "sigma": np.array([m["mode"] for m in sorted(st, key=lambda m: m["k"])]),
        "u": np.array([m["u"] for m in sorted(ctl, key=lambda m: m["k"])]),
        "sigma_bar": np.array([m["controller_mode"] for m in sorted(ctl, key=lambda m: m["k"])]),
        "held": np.array([m["held"] for m in sorted(ctl, key=lambda m: m["k"])]),
        "alpha": np.array([m["deception"] for m in sorted(ev, key=lambda m: m["k"])]),
        "beta": np.array([m["dos"] for m in sorted(ev, key=lambda m: m["k"])]),
    }


@pytest.mark.parametrize("reader", ["rosbags", "mcap_ros2"])
@pytest.mark.parametrize(("key", "spec", "seed"), [("a", "example1", None), ("inproc", "example1", None),
                                                    ("heavy", "heavy_yaml", 5)])
def test_graph_equals_reference_simulator(runs: dict[str, Path], reader: str, key: str, spec: str,
                                          seed: int | None) -> None:
    msgs = read_rosbags(runs[key]) if reader == "rosbags" else read_mcap_ros2(runs[key])[0]
    got = arrays(msgs)
    sc = scenario.load(str(runs[spec]) if spec in runs else spec).with_overrides(steps=STEPS, seed=seed)
    ref = simulate(sc, runs=4)  # run 0 of a batch: the batch must not change it
    assert np.array_equal(got["x"], ref.x[0]), "states differ"
    assert np.array_equal(got["sigma"], ref.sigma[0])
    assert np.array_equal(got["u"], ref.u[0]), "controls differ"
    assert np.array_equal(got["sigma_bar"], ref.sigma_bar[0])
    assert np.array_equal(got["alpha"], ref.alpha[0]) and np.array_equal(got["beta"], ref.beta[0])
    assert np.array_equal(got["held"], ref.held[0])


def test_message_counts_are_exact(runs: dict[str, Path]) -> None:
    msgs, _, summary = read_mcap_ros2(runs["heavy"])
    for topic, n in (("/rsw/plant/state", STEPS + 1), ("/rsw/plant/control", STEPS),
                     ("/rsw/attacker/events", STEPS), ("/rsw/controller/measurement", STEPS)):
        ks = sorted(m["k"] for m in msgs[topic])
        assert ks == list(range(n)), f"{topic}: each step exactly once"
    ev = {m["k"]: m for m in msgs["/rsw/attacker/events"]}
    for m in msgs["/rsw/controller/measurement"]:
        if ev[m["k"]]["dos"]:
            assert m["x"] == [] and m["mode"] == 0, "a lost slot must carry no data"
        else:
            assert len(m["x"]) == 2
    counts = {ch.topic: summary.statistics.channel_message_counts.get(cid, 0) for cid, ch in summary.channels.items()}
    assert counts["/rsw/plant/state"] == STEPS + 1


def test_dos_holds_and_asynchrony_after_switches(runs: dict[str, Path]) -> None:
    msgs = read_rosbags(runs["heavy"])
    g = arrays(msgs)
    meas = {m["k"]: m for m in msgs["/rsw/controller/measurement"]}
    sc = scenario.load(str(runs["heavy_yaml"]))
    assert g["beta"].sum() > 40 and g["alpha"].sum() > 30
    assert np.array_equal(g["held"], g["beta"])
    sbar, xbar = int(sc.switching.initial_mode), sc.xbar0
    for k in range(STEPS):
        if g["beta"][k]:
            assert g["sigma_bar"][k] == sbar
            assert np.allclose(g["u"][k], sc.K[sbar - 1] @ xbar, rtol=0, atol=1e-12)
        else:
            xbar, sbar = np.array(meas[k]["x"]), int(meas[k]["mode"])
    asynch = g["sigma_bar"] != g["sigma"][:-1]
    assert asynch.any() and np.all(g["beta"][asynch])
    first = [k for k in np.flatnonzero(asynch) if k == 0 or not asynch[k - 1]]
    assert all(g["sigma"][k] != g["sigma"][k - 1] for k in first), "asynchrony must start at a switch"


def test_deception_respects_bound(runs: dict[str, Path]) -> None:
    msgs = read_rosbags(runs["heavy"])
    gamma = scenario.load(str(runs["heavy_yaml"])).attack.gamma
    xas = [m["x_a"] for m in msgs["/rsw/attacker/events"] if m["deception"]]
    assert xas and all(np.linalg.norm(x) <= gamma * (1 + 1e-12) for x in xas)
    assert all(m["x_a"] == [] for m in msgs["/rsw/attacker/events"] if not m["deception"])


def test_attack_free_run_is_the_closed_loop(runs: dict[str, Path]) -> None:
    g = arrays(read_mcap_ros2(runs["free"])[0])
    sc = scenario.load(str(runs["free_yaml"]))
    assert not g["alpha"].any() and not g["beta"].any()
    x = sc.x0
    for k in range(STEPS):
        p = g["sigma"][k] - 1
        x = (sc.A[p] + sc.B[p] @ sc.K[p]) @ x
        assert np.allclose(g["x"][k + 1], x, rtol=1e-9, atol=1e-12)


def test_same_seed_gives_identical_contents(runs: dict[str, Path]) -> None:
    a, b, c = (read_mcap_ros2(runs[k])[0] for k in ("a", "b", "inproc"))
    key = itemgetter("k")
    for topic in a:  # repr: the monitor's NaN (no estimate yet) must compare equal to itself
        assert (repr(sorted(a[topic], key=key)) == repr(sorted(b[topic], key=key))
                == repr(sorted(c[topic], key=key))), topic


def test_file_is_self_describing_ros2_mcap(runs: dict[str, Path]) -> None:
    _, meta, summary = read_mcap_ros2(runs["a"])
    info = meta["rsw_run"]
    sc = scenario.load("example1")
    assert json.loads(info["A"]) == sc.A.tolist() and json.loads(info["K"]) == sc.K.tolist()
    assert json.loads(info["steps"]) == STEPS and json.loads(info["seed"]) == sc.seed
    assert json.loads(info["law"]) == "time" and len(json.loads(info["run_id"])) == 12
    assert scenario.from_text(info["scenario"]).to_dict() == sc.with_overrides(steps=STEPS).to_dict()
    assert json.loads(meta["rsw_result"]["complete"]) is True
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
        schema = summary.schemas[ch.schema_id]
        assert schema.encoding == "ros2msg"
        text = schema.data.decode()
        if ch.topic in ("/clock", "/rosout"):  # rosgraph_msgs/Clock, rcl_interfaces/Log: a Time, no Header
            assert "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in text
            continue
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
        assert "MSG: builtin_interfaces/Time" in text


def test_bad_scenario_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    data = scenario.load("example1").to_dict()
    data["attack"]["beta_bar"] = 1.7
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "out.mcap"
    res = rsw("run", str(bad), "--out", str(out))
    assert res.returncode == 2
    assert "attack.beta_bar" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()
    res = rsw("run", "no_such_scenario", "--out", str(out))
    assert res.returncode == 2 and "neither a built-in" in res.stderr and not out.exists()


def test_every_node_process_reports_its_cpu_time_last(runs: dict[str, Path]) -> None:
    """rsw bench reads each process's CPU per step from these lines (issue 15): one per process, all threads."""
    from rsw_bench.bench import _process_cpu_seconds
    from rsw_bringup import launcher

    for key, groups in (("a", {"plant", "attacker", "controller", "recorder"}),
                        ("inproc", {"plant,attacker,controller,recorder"})):
        logs = launcher.logs_dir(runs[key])
        cpu = _process_cpu_seconds(logs)
        assert set(cpu) == groups, (key, cpu)
        assert all(0.0 < s < 600.0 for s in cpu.values()), cpu
        for f in logs.glob("*.log"):  # the last line a process writes (teardown's own output aside)
            assert "used" in f.read_text().rstrip().splitlines()[-1], f
