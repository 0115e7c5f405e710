"""Real-time mode: the plant on a wall-clock timer, DoS as real drops, deadline misses recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import rsw

from integration.readers import read_rosbags
from rsw_analysis import inspect_run
from rsw_core import scenario
from rsw_core.simulate import simulate

STEPS = 200


@pytest.mark.parametrize(("spec", "law", "on_miss"), [("example1", "time", "hold"), ("example2", "mixed", "zero")])
def test_realtime_run_records_misses_and_matches_simulator_when_on_time(tmp_path: Path, spec: str, law: str,
                                                                        on_miss: str) -> None:
    out = tmp_path / "rt.mcap"
    res = rsw("run", spec, "--law", law, "--steps", str(STEPS), "--mode", "realtime", "--period-ms", "10",
              "--on-miss", on_miss, "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    s = inspect_run.inspect(out)
    assert s["complete"] and s["mode"] == "realtime" and s["steps"] == STEPS
    msgs = read_rosbags(out)
    applied = sorted(msgs_applied(out), key=lambda m: m[0])
    assert [k for k, *_ in applied] == list(range(STEPS))
    dos = np.array([m["dos"] for m in sorted(msgs["/rsw/attacker/events"], key=lambda m: m["k"])])
    miss = np.array([m for _, _, m, _ in applied])
    assert np.all(miss[dos]), "a DoS drop must show up as a deadline miss"
    assert s["deadline_misses"] == int(miss.sum()) and s["jitter_ms_p99"] is not None
    # real drops: no lost-slot notices, no control for a dropped step
    meas_k = {m["k"] for m in msgs["/rsw/controller/measurement"]}
    assert meas_k == set(np.flatnonzero(~dos).tolist())
    if s["deadline_misses_without_dos"] == 0:  # the graph kept up: the simulator's run, exactly
        ref = simulate(scenario.load(spec).with_overrides(steps=STEPS, law=law), runs=1)
        x = np.array([m["x"] for m in sorted(msgs["/rsw/plant/state"], key=lambda m: m["k"])])
        assert np.array_equal(x, ref.x[0])


def msgs_applied(path: Path) -> list[tuple[int, list[float], bool, int]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        for _s, ch, _m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if ch.topic == "/rsw/plant/applied":
                out.append((int(d.k), list(d.u), bool(d.deadline_miss), int(d.tick_ns)))
    return out


def test_bad_period_is_a_usage_error(tmp_path: Path) -> None:
    res = rsw("run", "example1", "--mode", "realtime", "--period-ms", "0", "--out", str(tmp_path / "x.mcap"))
    assert res.returncode == 2 and "--period-ms" in res.stderr and not (tmp_path / "x.mcap").exists()
