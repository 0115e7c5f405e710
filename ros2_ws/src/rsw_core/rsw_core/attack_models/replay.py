"""Replay: record the true states of a window of steps and later send them again in place of x(k)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from rsw_core.attack_models.base import BoolArray, Kind, Params, ParseContext
from rsw_core.fields import ScenarioError, integer
from rsw_core.linalg import Array

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario


@dataclass(frozen=True)
class ReplayParams(Params):
    """Which steps are recorded and when they are replayed, all in steps.

    Attributes:
        record_from: first recorded step (>= 0).
        window: number of recorded steps (>= 1): steps record_from..record_from+window-1.
        start: first replayed step (>= record_from + window, < the run's steps).
        duration: number of replayed steps (>= 1), None: to the end of the run.
    """

    model: ClassVar[str] = "replay"
    record_from: int
    window: int
    start: int
    duration: int | None = None


class ReplayDeception:
    """Replay: record the true states of a window, later send them again, cyclically, in place of x(k).

    Every replayed value was once a true state, so it looks plausible, and it is not bounded by the
    deception bound; the paper's analysis does not cover it. No randomness: the draws are ignored.
    """

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        d = sc.attack.deception
        assert isinstance(d, ReplayParams)
        self.d = d
        self.end = np.inf if d.duration is None else d.start + d.duration
        self.buffer = np.zeros((*batch, d.window, sc.n_x))

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        """(alpha(k), x_a(k)): record x(k) (batch, n_x) inside the window, replay it once started."""
        d = self.d
        if d.record_from <= k < d.record_from + d.window:
            self.buffer[..., k - d.record_from, :] = x
        active = d.start <= k < self.end
        x_a = self.buffer[..., (k - d.start) % d.window, :].copy() if active else np.zeros_like(x)
        return np.full(np.shape(x)[:-1], active, dtype=bool), x_a


class Plugin:
    """attack.deception: {model: replay, record_from, window, start, duration}."""

    name = "replay"
    kind: Kind = "deception"
    bernoulli = False
    params: tuple[str, ...] = ("record_from", "window", "start", "duration")
    required: tuple[str, ...] = ("record_from", "window", "start")
    units: Mapping[str, str] = {
        "record_from": "first recorded step", "window": "recorded steps",
        "start": "first replayed step, >= record_from + window", "duration": "replayed steps (default: to the end)"}
    summary = "recorded true states sent again, cyclically, in place of x(k) (not bounded by gamma)"

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> ReplayParams:
        """Steps as integers; replay starts after the recorded window and before the run ends."""
        record_from = integer(block["record_from"], f"{where}.record_from", 0)
        window = integer(block["window"], f"{where}.window", 1)
        start = integer(block["start"], f"{where}.start", record_from + window)
        duration = integer(block["duration"], f"{where}.duration", 1) if block.get("duration") is not None else None
        if ctx.steps is not None and start >= ctx.steps:
            raise ScenarioError(f"{where}.start", f"replay would start at step {start}, after the run's "
                                                  f"{ctx.steps} steps")
        return ReplayParams(record_from=record_from, window=window, start=start, duration=duration)

    def note(self, attack: AttackSpec) -> str:
        """Replay is not bounded by gamma: say so in ``rsw design``'s note."""
        return "replay (not bounded by gamma)"

    def twin_rate(self, params: Params, nominal: float, measured: float) -> tuple[float, str | None]:
        """The measured rate: replay has no nominal rate of its own."""
        return measured, f"Bernoulli twin at the replay's measured deception rate {measured:.4f} (bounded false data)"

    def stats(self, params: Params, flags: np.ndarray) -> dict[str, float]:
        """No extra figures."""
        return {}

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> ReplayDeception:
        """The replay of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return ReplayDeception(sc, batch)


MODEL = Plugin()
