"""Noise and the hosted detector through the real node graph: the lockstep run equals the simulator (issue 19).

One run of example3-noisy (process and measurement noise) under the stealthy deception, with a CUSUM
hosted in the controller node: the plant node draws w(k) and v(k) from the noise stream and publishes
the sensor's y(k) on /rsw/plant/sensor, the attacker forwards or replaces it, the controller publishes
the detector's status on /rsw/detector/status; both independent readers must give the simulator's
numbers bit for bit, and `rsw inspect` reports the detector.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml
from conftest import rsw

from integration.readers import read_mcap_ros2, read_rosbags
from integration.test_beyond_graph import monitor_rows
from integration.test_graph import arrays
from rsw_core import detect, scenario
from rsw_core.simulate import detector_run, monitor_run, simulate

STEPS = 150


def test_noisy_graph_with_stealthy_deception_equals_simulator(tmp_path: Path) -> None:
    data = scenario.load("example3-noisy").to_dict()
    data["steps"] = STEPS
    threshold = detect.chi2_threshold(0.01, 2)
    data["attack"].update(alpha_bar=0.0, beta_bar=0.0,
                          deception={"model": "stealthy", "detector": "chi2", "threshold": threshold, "start": 60})
    # The hosted CUSUM is not the one the attacker evades: a low threshold, so it does raise alarms.
    data["detector"] = {"kind": "cusum", "threshold": 3.0}
    path = tmp_path / "noisy.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "run.mcap"
    res = rsw("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    sc = scenario.load(str(path))
    ref = simulate(sc, runs=2)
    assert ref.y is not None
    mon = monitor_run(sc, ref)
    det = detector_run(sc, ref)
    assert det is not None and det["alarm"][0].any()
    for msgs in (read_rosbags(out), read_mcap_ros2(out)[0]):
        got = arrays(msgs)
        for f in ("x", "u", "sigma", "sigma_bar", "alpha", "beta"):
            assert np.array_equal(got[f], getattr(ref, f)[0]), f
        sensed = sorted((m for m in msgs["/rsw/plant/sensor"] if m["frame_id"] == "rsw"), key=lambda m: m["k"])
        assert [m["k"] for m in sensed] == list(range(STEPS))
        assert np.array_equal(np.array([m["x"] for m in sensed]), ref.y[0])
        meas = sorted((m for m in msgs["/rsw/controller/measurement"] if m["frame_id"] == "rsw"),
                      key=lambda m: m["k"])
        assert np.array_equal(np.array([m["x"] for m in meas]), ref.received[0])
        rows = monitor_rows(msgs)
        for f, v in rows.items():
            if f != "k":
                assert np.array_equal(v, mon[f][0], equal_nan=True), f
        status = sorted((m for m in msgs["/rsw/detector/status"] if m["frame_id"] == "rsw"), key=lambda m: m["k"])
        assert [m["k"] for m in status] == list(range(STEPS))
        for f in ("tested", "z", "statistic", "defined", "alarm", "threshold"):
            assert np.array_equal(np.array([m[f] for m in status]), det[f][0]), f
    assert np.array_equal(np.flatnonzero(ref.alpha[0]), np.arange(60, STEPS))
    # From its start on, the residual stays under the threshold the stealthy attacker was given (before it,
    # genuine noise may cross: those are false alarms).
    model = detect.ResidualModel.of(sc)
    z, tested = detect.residuals(model, ~ref.beta, ref.received, ref.sigma[:, :-1], ref.u)
    assert tested[0, 1:].all() and z[0, 60:].max() <= threshold
    ins = rsw("inspect", str(out), "--json")
    assert ins.returncode == 0, ins.stderr
    summary = json.loads(ins.stdout)["detector"]
    assert summary["kind"] == "cusum" and summary["alarms"] == int(det["alarm"][0].sum())
    assert summary["first_alarm_k"] == int(np.flatnonzero(det["alarm"][0])[0])
    # `rsw plot` draws the detector beside the other figures; opened as an image, it is not blank.
    figs = rsw("plot", str(out), "--out", str(tmp_path / "figs"))
    assert figs.returncode == 0, figs.stderr
    pngs = [Path(p) for p in figs.stdout.split()]
    assert [p.name.rsplit("-", 1)[-1] for p in pngs] == ["modes.png", "norm.png", "states.png", "monitor.png",
                                                          "detector.png"]
    import matplotlib.image

    img = matplotlib.image.imread(pngs[-1])
    assert img.shape[0] > 300 and img.shape[1] > 600 and float(img[..., :3].std()) > 0.05
