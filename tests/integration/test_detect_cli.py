"""`rsw detect` as a script sees it: the JSON contract, the ROC figure and bad input (issue 19)."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import rsw


def test_detect_json_contract_and_plot(tmp_path: Path) -> None:
    png = tmp_path / "roc.png"
    res = rsw("detect", "example3-noisy", "--detector", "chi2", "--fa-rate", "0.02", "--runs", "10", "--steps", "80",
              "--attack", "stealthy", "--attack", "replay", "--json", "--plot", str(png))
    assert res.returncode == 0, res.stderr
    js = json.loads(res.stdout)
    assert js["detector"] == "chi2" and js["target_false_alarm_rate"] == 0.02
    assert 0.0 <= js["false_alarm_rate"] < 0.08
    assert set(js["attacks"]) == {"stealthy", "replay"}
    for fig in js["attacks"].values():
        assert 0.0 <= fig["detection_probability"] <= 1.0 and "mean_delay_steps" in fig
    assert js["attacks"]["stealthy"]["detection_probability"] == 0.0
    assert png.stat().st_size > 10_000 and len(js["roc"]) >= 5


def test_detect_bad_input_exits_2_naming_the_flag(tmp_path: Path) -> None:
    """Through the script (the rest of the flag checks run in-process: tests/unit/test_detect.py)."""
    cases = [
        (["example3", "--detector", "chi2"], "no noise block"),
        (["example3-noisy", "--detector", "chi2", "--plot", str(tmp_path / "roc.txt")], "--plot: must name a .png"),
    ]
    for args, text in cases:
        res = rsw("detect", *args)
        assert res.returncode == 2, (args, res.stderr)
        assert text in res.stderr and "Traceback" not in res.stderr, (args, res.stderr)
    assert not any(tmp_path.iterdir())
