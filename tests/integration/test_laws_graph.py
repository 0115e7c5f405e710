"""Each switching law through the real node graph equals the reference simulator for a seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import rsw

from integration.readers import read_rosbags
from integration.test_graph import arrays
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 200


@pytest.mark.parametrize(("spec", "law"), [("example2", "time"), ("example2", "state"), ("example2", "mixed"),
                                           ("example3-mixed-feasible", "mixed")])
def test_law_in_graph_equals_simulator(tmp_path: Path, spec: str, law: str) -> None:
    out = tmp_path / f"{spec}-{law}.mcap"
    res = rsw("run", spec, "--law", law, "--steps", str(STEPS), "--out", str(out))
    assert res.returncode == 0, res.stderr
    msgs = read_rosbags(out)
    got = arrays(msgs)
    ref = simulate(scenario.load(spec).with_overrides(steps=STEPS, law=law), runs=2)
    assert np.array_equal(got["x"], ref.x[0]) and np.array_equal(got["u"], ref.u[0])
    assert np.array_equal(got["sigma"], ref.sigma[0]) and np.array_equal(got["sigma_bar"], ref.sigma_bar[0])
    strategy = [m["strategy"] for m in sorted(msgs["/rsw/plant/state"], key=lambda m: m["k"])]
    assert strategy == ref.strategy[0].tolist()
    if law != "time":
        s2 = ref.strategy[0, :-1] == 2
        assert np.all(got["u"][s2] == 0.0)
    for m in msgs["/rsw/controller/measurement"]:
        if m["x"] == []:
            assert m["strategy"] == 0 and m["mode"] == 0, "a lost slot leaks nothing"
