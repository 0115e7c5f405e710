"""`rsw stress` and `rsw beyond`: the real commands, their numbers and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import rsw

from rsw_core import scenario, stress


def run_json(*args: str) -> dict:
    res = rsw("stress", *args, "--json")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_stress_bursty_reports_against_psi_and_the_twin(tmp_path: Path) -> None:
    png = tmp_path / "ge.png"
    r = run_json("example3", "--attack", "gilbert_elliott", "--param", "burst=8", "--runs", "300", "--steps", "400",
                 "--plot", str(png))
    assert png.stat().st_size > 10_000
    assert r["attack"]["dos"] == {"model": "gilbert_elliott", "burst": 8}
    assert "dos" not in r["baseline_attack"] and r["baseline_attack"]["beta_bar"] == 0.13
    m, b = r["model_result"], r["baseline_result"]
    assert abs(m["attack"]["dos_rate"] - 0.13) < 0.02 and abs(m["attack"]["mean_burst"] - 8) < 1.5
    assert b["attack"]["mean_burst"] < 1.4  # geometric with mean 1/(1 - 0.13) = 1.15
    assert r["psi"] == pytest.approx(0.0650235, rel=1e-4) and r["quantity"].startswith("E||xtilde")
    for res in (m, b):
        lo, hi = res["fraction_exceeding_ci95"]
        assert 0.0 <= lo <= res["fraction_exceeding"] <= hi <= 1.0
        assert res["bound_holds_in_mean"] == (res["max_ms_in_tail"] <= r["threshold"])
    assert len(r["model_ms"]) == 401 and m["monitor"]["runs_with_dos_alarm"] > b["monitor"]["runs_with_dos_alarm"]


def test_stress_replay_of_the_transient_breaks_the_bound() -> None:
    r = run_json("example3", "--attack", "replay", "--param", "alpha_bar=0", "--param", "record_from=0",
                 "--param", "window=30", "--param", "start=100", "--runs", "100", "--steps", "400")
    m, b = r["model_result"], r["baseline_result"]
    assert not m["bound_holds_in_mean"] and m["fraction_exceeding"] > 0.9
    assert b["bound_holds_in_mean"] and b["fraction_exceeding"] == 0.0
    assert m["attack"]["max_x_a_norm"] == pytest.approx(np.sqrt(2.0))  # x0 = [1, -1] replayed
    assert m["monitor"]["runs_with_bound_alarm"] > 0.9 and b["monitor"]["runs_with_bound_alarm"] == 0.0
    text = rsw("stress", "example3", "--attack", "replay", "--param", "alpha_bar=0", "--param", "record_from=0",
               "--param", "window=30", "--param", "start=100", "--runs", "50", "--steps", "400").stdout
    assert "bound BREAKS in the mean under replay" in text


def test_stress_mixed_law_is_judged_by_convergence() -> None:
    r = run_json("example2", "--attack", "budgeted", "--param", "window=12", "--param", "max_intervals=2",
                 "--param", "max_steps=6", "--param", "length=3", "--runs", "100", "--steps", "300")
    assert r["psi"] == 0.0 and r["threshold"] == pytest.approx(2e-6) and r["quantity"] == "E||x(k)||^2"
    assert r["model_result"]["attack"]["max_dos_steps_per_window"] <= 6
    assert r["model_result"]["bound_holds_in_mean"]


def test_bernoulli_twin_of_a_bernoulli_burst_is_the_same_run() -> None:
    """GE with burst 1/(1-beta) is the Bernoulli channel, so the model and its twin coincide exactly."""
    sc = scenario.load("example3")
    res = stress.stress(sc, "gilbert_elliott", {"burst": 1 / (1 - 0.13)}, runs=50, steps=200, with_monitor=False)
    assert np.array_equal(res["_curves"]["model_ms"], res["_curves"]["baseline_ms"])


@pytest.mark.parametrize(("args", "text"), [
    (["--attack", "gilbert_elliott", "--param", "burst=0.5"], "attack.dos.burst"),
    (["--attack", "gilbert_elliott", "--param", "burst=3", "--param", "window=4"], "attack.dos.window"),
    (["--attack", "gilbert_elliott"], "--attack gilbert_elliott needs --param burst=N"),
    # every missing parameter at once, named as the --param to type
    (["--attack", "budgeted", "--param", "window=10"],
     "--attack budgeted needs --param max_intervals=N --param max_steps=N --param length=N"),
    (["--attack", "replay", "--param", "record_from=0", "--param", "window=10", "--param", "start=5"],
     "attack.deception.start"),
    (["--attack", "adaptive", "--param", "burst=3"], "--param burst"),
    (["--attack", "bernoulli", "--param", "beta_bar"], "--param"),
    (["--attack", "bernoulli", "--param", "beta_bar=1.5"], "attack.beta_bar"),
    (["--attack", "bernoulli", "--runs", "0"], "--runs"),
    (["--attack", "bernoulli", "--plot", "x.pdf"], "--plot"),
])
def test_stress_bad_input_names_the_field(args: list[str], text: str) -> None:
    res = rsw("stress", "example3", *args, "--steps", "50")
    assert res.returncode == 2 and text in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert res.stdout == ""


def test_stress_unknown_model_is_a_usage_error() -> None:
    res = rsw("stress", "example3", "--attack", "bursty")
    assert res.returncode == 2 and "invalid choice" in res.stderr


def test_design_notes_an_attack_model_the_lmis_do_not_assume(tmp_path: Path) -> None:
    data = scenario.load("example3").to_dict()
    data["attack"]["dos"] = {"model": "gilbert_elliott", "burst": 5}
    path = tmp_path / "ge.yaml"
    path.write_text(yaml.safe_dump(data))
    res = rsw("design", str(path))
    assert res.returncode == 0, res.stderr
    assert "assume independent Bernoulli attacks" in res.stdout and "Gilbert-Elliott" in res.stdout


def test_beyond_regenerates_the_document(tmp_path: Path) -> None:
    md = tmp_path / "BEYOND.md"
    res = rsw("beyond", "--runs", "20", "--steps", "400", "--out", str(md), timeout=600)
    assert res.returncode == 0, res.stderr
    text = md.read_text()
    for head in ("## Example 3 (time law)", "### Bursty DoS", "### Budgeted DoS placed after switches", "### Replay",
                 "### Adaptive deception", "## Example 2 (mixed law", "## Where it breaks", "## The online monitor"):
        assert head in text, head
    figs = sorted(p.name for p in (tmp_path / "figures").glob("beyond-*.png"))
    assert len(figs) == 9
    for name in figs:  # every figure but the standalone stress plot is in the text
        assert (f"figures/{name})" in text) == (name != "beyond-ex3-replay-stress.png"), name
    assert "**Verdict: replaying the transient breaks the bound**" in text
    assert rsw("beyond", "--runs", "0").returncode == 2
