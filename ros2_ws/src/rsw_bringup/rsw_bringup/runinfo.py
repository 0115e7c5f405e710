"""What an rsw recording says about itself: the `rsw_run` and `rsw_result` metadata records.

One typed contract shared by the writer (the recorder, `rsw recover`) and the readers (`rsw
inspect`, the Monte Carlo tools), as rosbags shares its `Metadata` between reader and writer. MCAP
metadata values are strings: every value is stored as JSON, except the scenario (its YAML text)
and its name (plain text), as rsw has always written them. A reader gets a partial record when a
file is damaged or from an older rsw (keys it cannot parse are left out), never an exception.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, TypedDict, cast

RUN_RECORD = "rsw_run"
RESULT_RECORD = "rsw_result"
TEXT_KEYS = frozenset({"scenario", "name"})
"""Keys stored as plain text rather than JSON."""


class RunInfo(TypedDict, total=False):
    """`rsw_run`: written when the recording starts.

    Attributes:
        scenario: the resolved scenario as YAML (what the nodes ran).
        name, seed, steps, law: the scenario's name, seed, planned steps N and switching law.
        A, B, K: per-mode matrices as nested lists, the paper's mode order (1-based modes).
        x0: the initial state.
        run_id, run_index: the run's id and index (run r uses simulator run r's seed streams).
        mode, period_ms, on_miss: lockstep or realtime, the step period [ms], the miss policy.
        namespace: the nodes' namespace; the loop topics are NAMESPACE/plant/state, ... (default /rsw).
    """

    scenario: str
    name: str
    A: list[Any]
    B: list[Any]
    K: list[Any]
    x0: list[float]
    seed: int
    steps: int
    law: str
    run_id: str
    run_index: int
    mode: str
    period_ms: float
    on_miss: str
    namespace: str


class ForeignPublisher(TypedDict):
    """A publisher on a recorded topic that is not one of the run's nodes, as the graph showed it."""

    node: str  # its node's full name, e.g. /rsw/rogue_peer
    gid: str  # the DDS endpoint's GID, dotted hex (its writer's GUID)
    reliability: str
    durability: str


class RunResult(TypedDict, total=False):
    """`rsw_result`: written when the recording is finalized (and by `rsw recover`).

    Attributes:
        complete: every topic holds every step of the run.
        steps_recorded: steps present on every per-step topic but the state's.
        counts: messages written per topic.
        error: why the recorder stopped before the run completed (disk full), when it did.
        foreign: messages per topic that were not the run's own (rsw_graph.origin), recorded apart.
        foreign_publishers: per topic, the publishers the recorder saw in the graph that are not the
            run's nodes (polled once a second, so a peer that came and went in between is missing).
        recovered, recovered_from, original_result: set by `rsw recover` on a rewritten file.
    """

    complete: bool
    steps_recorded: int
    counts: dict[str, int]
    error: str
    foreign: dict[str, int]
    foreign_publishers: dict[str, list[ForeignPublisher]]
    recovered: bool
    recovered_from: str
    original_result: Any


def encode(record: Mapping[str, Any]) -> dict[str, str]:
    """A RunInfo or RunResult as MCAP metadata (string values, insertion order kept)."""
    return {k: (str(v) if k in TEXT_KEYS else json.dumps(v)) for k, v in record.items()}


def _decode(raw: Mapping[str, str], keep_text: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if k in TEXT_KEYS:
            out[k] = v
            continue
        try:
            out[k] = json.loads(v)
        except ValueError:
            if keep_text:  # not JSON (hand-written or damaged): keep the text for the reader to show
                out[k] = v
    return out


def decode_run(raw: Mapping[str, str]) -> RunInfo:
    """The `rsw_run` record of a file; a value that is not JSON is left out (damaged or foreign file)."""
    return cast(RunInfo, _decode(raw, keep_text=False))


def decode_result(raw: Mapping[str, str]) -> RunResult:
    """The `rsw_result` record of a file (empty if the recorder never finalized it); non-JSON values as text."""
    return cast(RunResult, _decode(raw, keep_text=True))
