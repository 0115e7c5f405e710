"""The summary of one recorded run: the typed contract behind `rsw inspect --json`.

`inspect_run.summarize` builds it; the command line, the Monte Carlo tools, the plots and the
benchmarks read it. Its keys and their JSON form are documented (docs/TOOLS_NOTES.md, README) and
kept stable: a key is added, never renamed.
"""

from __future__ import annotations

from typing import Any, TypedDict

from rsw_bringup.runinfo import ForeignPublisher


class AlarmEvent(TypedDict):
    """One raise or clear on /rsw/monitor/alarm."""

    k: int
    kind: str
    raised: bool
    estimate: float
    low: float
    high: float
    design: float


class MonitorSummary(TypedDict):
    """The online monitor's last status against the design rates, and its alarm history."""

    k: int
    design_alpha_bar: float | None
    design_beta_bar: float | None
    dos_rate: float
    dos_ci95: list[float]
    deception_rate: float
    deception_ci95: list[float]
    tested: int
    flagged: int
    beyond_bound: int
    alarm_now: list[str]
    alarms: list[AlarmEvent]
    steps_with_alarm: dict[str, int]


class DetectorSummary(TypedDict):
    """The controller-hosted residual detector over the run (/rsw/detector/status)."""

    kind: str | None
    threshold: float
    tested: int
    alarms: int
    first_alarm_k: int | None
    max_statistic: float | None


class TimingSummary(TypedDict, total=False):
    """Real-time runs only: deadline misses and step-period jitter [ms]."""

    period_ms: float
    on_miss: str | None
    deadline_misses: int
    deadline_misses_without_dos: int
    miss_rate_without_dos: float | None
    jitter_ms_p50: float | None
    jitter_ms_p99: float | None
    jitter_ms_max: float | None


class RunSummary(TimingSummary):
    """What `rsw inspect` says about one file (the timing keys only for real-time runs)."""

    file: str
    scenario: str
    seed: int | None
    run_index: int | None
    run_id: str | None
    law: str | None
    sample_time: float
    steps: int
    planned_steps: int | None
    topics: dict[str, int]
    foreign_messages: dict[str, int]
    foreign_publishers: dict[str, list[ForeignPublisher]]  # publishers not of the run's nodes, per topic
    deception_steps: int
    deception_attempts: int
    dos_steps: int
    async_steps: int
    mode_switches: int
    strategy_changes: int
    final_k: int | None
    final_norm: float | None
    tail_ms: float | None
    psi: float | None
    complete: bool
    truncated: bool
    has_rsw_run: bool
    namespace: str
    recorder_result: dict[str, Any] | None
    stop_reason: str | None
    mode: str
    monitor: MonitorSummary | None
    detector: DetectorSummary | None
