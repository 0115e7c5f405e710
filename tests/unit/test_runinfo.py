"""The run-record contract (rsw_bringup.runinfo) and the run-parameter contract (rsw_graph.params)."""

from __future__ import annotations

import json

import yaml

from rsw_bringup import runinfo
from rsw_graph import params


def test_run_record_round_trip_keeps_types_and_text() -> None:
    info = runinfo.RunInfo(scenario="name: x\nsteps: 3\n", name="x", A=[[[1.0]]], seed=7, steps=3, law="time",
                           run_id="abc", run_index=2, mode="lockstep", period_ms=10.0, on_miss="hold")
    raw = runinfo.encode(info)
    assert all(isinstance(v, str) for v in raw.values())
    assert raw["scenario"] == "name: x\nsteps: 3\n"  # YAML text, not JSON
    assert raw["seed"] == "7" and raw["run_id"] == '"abc"' and raw["name"] == "x"
    assert list(raw) == list(info)  # insertion order is what the file shows
    assert runinfo.decode_run(raw) == info


def test_damaged_values_are_left_out_of_the_run_record_but_kept_in_the_result() -> None:
    assert runinfo.decode_run({"seed": "not json", "steps": "5"}) == {"steps": 5}
    assert runinfo.decode_result({"complete": "true", "note": "hand written"}) == {"complete": True,
                                                                                   "note": "hand written"}


def test_result_record_matches_what_recover_writes() -> None:
    res = runinfo.RunResult(complete=False, recovered=True, steps_recorded=4, counts={"/rsw/plant/state": 5},
                            original_result={"complete": "false"})
    raw = runinfo.encode(res)
    assert json.loads(raw["original_result"]) == {"complete": "false"}
    assert runinfo.decode_result(raw) == res


def test_params_file_holds_every_field_with_ros_types() -> None:
    p = params.RunParams(scenario_file="/tmp/s.yaml", output="/tmp/o.mcap", run_id="r", run_index=3, record=False,
                         mode="realtime", period_ms=5, on_miss="zero")  # an int period must still be a double
    doc = yaml.safe_load(params.params_yaml(p))
    values = doc["/**"]["ros__parameters"]
    assert values == {"scenario_file": "/tmp/s.yaml", "output": "/tmp/o.mcap", "run_id": "r", "run_index": 3,
                      "record": False, "mode": "realtime", "period_ms": 5.0, "on_miss": "zero",
                      "foxglove_port": 0, "foxglove_host": "127.0.0.1", "file_writer": "inline"}
    assert isinstance(values["period_ms"], float)
    assert p.check() == ""


def test_params_check_names_what_is_wrong() -> None:
    assert "scenario_file" in params.RunParams(scenario_file="").check()
    assert "mode='fast'" in params.RunParams(scenario_file="s", mode="fast").check()
    assert "period_ms=0" in params.RunParams(scenario_file="s", period_ms=0).check()
    assert "file_writer='thread'" in params.RunParams(scenario_file="s", file_writer="thread").check()
