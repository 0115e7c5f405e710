"""rsw_analysis.inspect_run's pure parts: the bulk CDR decoder on real serialized messages, the step
counts of the summary, and the text it prints. (rsw_analysis.summary holds only TypedDicts.)"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from rsw_analysis import inspect_run
from rsw_analysis.inspect_run import FIELDS, RunData, decode
from rsw_bringup import runinfo
from rsw_bringup.recorder import MSG_CLASSES
from rsw_graph import topics


def _message(type_name: str, k: int, frame_id: str = topics.FRAME_ID, width: int = 2) -> Any:
    """A message of type_name whose every field is a function of k (arrays of `width` values)."""
    m = MSG_CLASSES[type_name]()
    m.header.frame_id = frame_id
    m.header.stamp.sec = k % 2**31
    for name, kind in FIELDS[type_name]:
        value: Any = {"u64": k if name == "k" else 2**40 + 3 * k, "f64": k + 0.25, "u8": k % 3 + 1,
                      "bool": k % 2 == 1, "f64[]": [k + 0.5 * i for i in range(width)]}[kind]
        setattr(m, name, value)
    return m


@pytest.mark.parametrize("type_name", sorted(FIELDS))
def test_decode_gives_every_field_of_every_recorded_type_sorted_by_k(type_name: str) -> None:
    """The fast columnar path must agree with the message contents, field by field, for each type."""
    ks = [5, 0, 3]
    cols = decode([bytes(serialize_message(_message(type_name, k))) for k in ks], type_name)
    assert set(cols) == {name for name, _ in FIELDS[type_name]} | {"own"}
    for name, kind in FIELDS[type_name]:
        want = [getattr(_message(type_name, k), name) for k in sorted(ks)]
        if kind == "f64[]":
            np.testing.assert_array_equal(cols[name], np.array([list(w) for w in want]))
        else:
            assert cols[name].tolist() == list(want), name
    assert cols["own"].tolist() == [True, True, True]


def test_decode_pads_arrays_with_nan_and_marks_other_frame_ids_as_not_own() -> None:
    """Messages of different lengths are decoded in separate groups and merged back in k order."""
    t = "rsw_msgs/msg/PlantState"
    msgs = [_message(t, 2, width=3), _message(t, 0, width=1), _message(t, 1, frame_id="rogue", width=2),
            _message(t, 3, width=0)]
    cols = decode([bytes(serialize_message(m)) for m in msgs], t)
    assert cols["k"].tolist() == [0, 1, 2, 3]
    np.testing.assert_array_equal(cols["x"], [[0.0, np.nan, np.nan], [1.0, 1.5, np.nan], [2.0, 2.5, 3.0],
                                              [np.nan, np.nan, np.nan]])
    assert cols["own"].tolist() == [True, False, True, True]
    assert cols["mode"].tolist() == [1, 2, 3, 1]


def test_decode_keeps_nan_and_k_beyond_int64() -> None:
    """A NaN field must not make the layout cross-check fail, and a k >= 2**63 must not wrap negative."""
    t = "rsw_msgs/msg/MonitorStatus"
    m = _message(t, 4)
    m.residual = math.nan
    cols = decode([bytes(serialize_message(m))], t)
    assert math.isnan(cols["residual"][0]) and cols["dos_rate"].tolist() == [4.25]
    big = _message("rsw_msgs/msg/PlantState", 2**63 + 1)
    assert decode([bytes(serialize_message(big))], "rsw_msgs/msg/PlantState")["k"].tolist() == [2**63 + 1]


def test_decode_of_nothing_is_empty_columns() -> None:
    cols = decode([], "rsw_msgs/msg/ControlInput")
    assert {n: c.shape for n, c in cols.items()} == {"k": (0,), "u": (0, 0), "controller_mode": (0,),
                                                     "held": (0,), "own": (0,)}


@pytest.mark.parametrize(("v", "n"), [([], 0), ([2], 0), ([1, 1, 2, 2, 1], 2), ([1, 2, 1, 2], 3)])
def test_changes_counts_neighbours_that_differ(v: list[int], n: int) -> None:
    assert inspect_run._changes(np.array(v)) == n


def test_async_steps_in_lockstep_compare_mode_and_controller_mode_per_k() -> None:
    k = np.arange(4)
    assert inspect_run._async_steps(k, np.array([1, 2, 2, 1]), k, np.array([1, 1, 2, 2])) == 2


def test_async_steps_hold_the_controllers_mode_over_dropped_control_messages() -> None:
    """Eq. (3): with no message at k the controller keeps its mode; before its first, that is sigma(0).
    x(N) (k=4 here) has no control step and is not compared."""
    sk, sigma = np.arange(5), np.array([1, 2, 1, 1, 2])
    ck, sbar = np.array([1, 3]), np.array([2, 1])
    # held: k0 sigma(0)=1, k1 2, k2 2 (held), k3 1 -> only k2 differs
    assert inspect_run._async_steps(sk, sigma, ck, sbar) == 1
    assert inspect_run._async_steps(np.array([0, 0, 1]), np.array([1, 2, 2]), np.array([0, 1]), np.array([1, 2])) == 0
    assert inspect_run._async_steps(sk, sigma, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)) == 0


def test_num_prints_none_as_a_dash() -> None:
    assert [inspect_run._num(None), inspect_run._num(1 / 3), inspect_run._num(0.5, ".3f")] == ["-", "0.333333",
                                                                                               "0.500"]


def test_format_foreign_is_ros2_bag_infos_shape() -> None:
    s = {"file": "x.mcap", "profile": "ros2", "library": "lib", "truncated": True, "duration_s": 1.5,
         "messages": 3, "topics": [{"name": "/a", "type": "std_msgs/msg/String", "count": 2,
                                    "serialization_format": "cdr"},
                                   {"name": "/long", "type": "", "count": 1, "serialization_format": "cdr"}]}
    assert inspect_run.format_foreign(s) == (
        "x.mcap: not an rsw run (no rsw_run metadata); an MCAP file of profile 'ros2' written by 'lib' (TRUNCATED)\n"
        "  Duration:    1.5 s\n  Messages:    3\n  Topics:      2\n"
        "    /a     | Type: std_msgs/msg/String | Count: 2 | Serialization Format: cdr\n"
        "    /long  | Type:  | Count: 1 | Serialization Format: cdr")
    assert "  Duration:    -\n" in inspect_run.format_foreign({**s, "duration_s": None})


def _run(steps: int, recorded: int, complete: bool) -> RunData:
    """A lockstep run of `steps` planned steps whose first `recorded` steps are in the columns."""
    cols = {t: decode([bytes(serialize_message(_message(FIELDS_OF[t], k))) for k in range(n)], FIELDS_OF[t])
            for t, n in [(topics.STATE, recorded + 1), (topics.MEASUREMENT, recorded), (topics.CONTROL, recorded),
                         (topics.EVENTS, recorded)]}
    info = runinfo.encode(runinfo.RunInfo(name="unit", seed=3, steps=steps, law="time", mode="lockstep",
                                          run_index=0, scenario="sample_time: 0.5\n"))
    return RunData(path=Path("unit.mcap"), topics=cols, counts={t: len(c["k"]) for t, c in cols.items()},
                   metadata={runinfo.RUN_RECORD: info,
                             runinfo.RESULT_RECORD: runinfo.encode(runinfo.RunResult(complete=complete))})


FIELDS_OF = {topics.STATE: "rsw_msgs/msg/PlantState", topics.MEASUREMENT: "rsw_msgs/msg/PlantState",
             topics.CONTROL: "rsw_msgs/msg/ControlInput", topics.EVENTS: "rsw_msgs/msg/AttackEvent"}


def test_summary_of_a_complete_run() -> None:
    s = inspect_run.summarize(_run(3, 3, complete=True))
    assert (s["steps"], s["planned_steps"], s["complete"], s["final_k"]) == (3, 3, True, 3)
    # x(k) = [k, k + 0.5]; events: deception at odd k, and dos too (both fields are k % 2 == 1)
    assert s["final_norm"] == pytest.approx(math.hypot(3, 3.5))
    assert (s["deception_attempts"], s["dos_steps"], s["deception_steps"]) == (1, 1, 0)
    assert s["mode_switches"] == 3  # mode = k % 3 + 1 over k = 0..3: 1 2 3 1
    text = inspect_run.format_summary(s)
    assert text.splitlines()[0] == "unit.mcap"
    assert "  steps:       3 of 3 planned (lockstep, 1.5 s of simulated time at 0.5 s/step)  -> complete" in text


def test_summary_of_a_run_that_stopped_early_says_incomplete() -> None:
    """The recorder's own `complete` is not enough: the steps in the file must reach the plan."""
    s = inspect_run.summarize(_run(5, 3, complete=True))
    assert (s["steps"], s["complete"]) == (3, False)
    assert "-> INCOMPLETE (stopped before its planned steps)" in inspect_run.format_summary(s)
