"""Budgeted DoS: drops within frequency and duration bounds, placed right after each mode switch (or at random)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from rsw_core.attack_models.base import BoolArray, Kind, Params, ParseContext
from rsw_core.fields import ScenarioError, choice, integer, number
from rsw_core.linalg import Array

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario

PLACEMENTS = ("after_switch", "random")


@dataclass(frozen=True)
class BudgetedParams(Params):
    """The budget, all counts in steps of the sample time.

    Attributes:
        window: length of the sliding window the budget applies to, steps (1..1e6).
        max_intervals: at most this many attack intervals start in any window (0..window).
        max_steps: at most this many steps are attacked in any window (0..window).
        length: steps an interval lasts unless the step budget ends it (1..window).
        placement: after_switch (start at the first step of each new mode) or random.
        start_prob: with placement random, probability per step that an interval starts (else None).
    """

    model: ClassVar[str] = "budgeted"
    window: int
    max_intervals: int
    max_steps: int
    length: int
    placement: str = "after_switch"
    start_prob: float | None = None


class BudgetedDos:
    """DoS within frequency and duration bounds, placed where it hurts: right after each mode switch.

    In every `window` consecutive steps at most `max_intervals` intervals start and at most `max_steps`
    steps are attacked; an interval lasts `length` steps unless the step budget ends it first. After a
    switch the controller keeps the old mode's gain for as long as the packets are dropped, the
    asynchronous case the paper's guarantee pays for with rho_u; a budget-bound attacker spends its
    budget exactly there. The counts are kept over a ring of the last `window` steps, so the bounds
    hold for every window, not only aligned ones.
    """

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        d = sc.attack.dos
        assert isinstance(d, BudgetedParams)
        self.d = d
        self.W = d.window
        self.attacked = np.zeros((*batch, self.W), dtype=bool)
        self.started = np.zeros((*batch, self.W), dtype=bool)
        self.n_attacked = np.zeros(batch, dtype=np.int64)
        self.n_started = np.zeros(batch, dtype=np.int64)
        self.remaining = np.zeros(batch, dtype=np.int64)
        self.prev_sigma: np.ndarray | None = None

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        """beta(k), shape batch: start an interval where triggered and the window's budgets allow it."""
        d, slot = self.d, k % self.W
        sigma = np.asarray(sigma)
        # Counts over steps k-W+1 .. k-1: drop what step k-W left in this slot.
        n_att = self.n_attacked - self.attacked[..., slot]
        n_start = self.n_started - self.started[..., slot]
        if d.placement == "after_switch":
            trigger = (sigma != self.prev_sigma) if self.prev_sigma is not None else np.zeros(sigma.shape, dtype=bool)
        else:
            assert d.start_prob is not None
            trigger = uniform[..., 1] < d.start_prob
        start = (self.remaining == 0) & trigger & (n_start < d.max_intervals)
        remaining = np.where(start, d.length, self.remaining)
        beta = (remaining > 0) & (n_att < d.max_steps)
        started = start & beta
        self.remaining = np.where(beta, remaining - 1, 0)
        self.attacked[..., slot] = beta
        self.started[..., slot] = started
        self.n_attacked = n_att + beta
        self.n_started = n_start + started
        self.prev_sigma = sigma.copy()
        return beta


class Plugin:
    """attack.dos: {model: budgeted, window, max_intervals, max_steps, length, placement, start_prob}."""

    name = "budgeted"
    kind: Kind = "dos"
    bernoulli = False
    params: tuple[str, ...] = ("window", "max_intervals", "max_steps", "length", "placement", "start_prob")
    required: tuple[str, ...] = ("window", "max_intervals", "max_steps", "length")
    units: Mapping[str, str] = {
        "window": "sliding window of the budget, steps", "max_intervals": "intervals started per window",
        "max_steps": "attacked steps per window", "length": "steps per interval",
        "placement": "after_switch or random", "start_prob": "probability per step of starting (placement random)"}
    summary = ("at most max_intervals intervals of at most length steps and max_steps attacked steps in any "
               "window steps, started after each mode switch or at random")

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> BudgetedParams:
        """Check the budgets against the window (all in steps); start_prob only with placement random."""
        window = integer(block["window"], f"{where}.window", 1, 1_000_000)
        max_steps = integer(block["max_steps"], f"{where}.max_steps", 0, window)
        spec = BudgetedParams(window=window,
                              max_intervals=integer(block["max_intervals"], f"{where}.max_intervals", 0, window),
                              max_steps=max_steps, length=integer(block["length"], f"{where}.length", 1, window),
                              placement=choice(block.get("placement", "after_switch"), f"{where}.placement",
                                               PLACEMENTS))
        if spec.placement == "random":
            if "start_prob" not in block:
                raise ScenarioError(f"{where}.start_prob", "is required with placement random")
            return BudgetedParams(**{**vars(spec), "start_prob": number(block["start_prob"], f"{where}.start_prob",
                                                                        0.0, 1.0)})
        if "start_prob" in block:
            raise ScenarioError(f"{where}.start_prob", "is only allowed with placement random")
        return spec

    def note(self, attack: AttackSpec) -> str:
        """The budget in words, for ``rsw design``."""
        p = attack.dos
        assert isinstance(p, BudgetedParams)
        return f"budgeted DoS (at most {p.max_steps} of any {p.window} steps)"

    def twin_rate(self, params: Params, nominal: float, measured: float) -> tuple[float, str | None]:
        """The measured rate: a budget has no nominal rate of its own."""
        return measured, f"Bernoulli twin at the budgeted attack's measured DoS rate {measured:.4f}"

    def stats(self, params: Params, flags: np.ndarray) -> dict[str, float]:
        """The worst count of attacked steps in any window of the budget, over all runs."""
        assert isinstance(params, BudgetedParams)
        beta, w = flags, params.window
        c = np.concatenate([np.zeros((beta.shape[0], 1)), np.cumsum(beta, axis=1)], axis=1)
        return {"max_dos_steps_per_window": int((c[:, w:] - c[:, :-w]).max() if beta.shape[1] >= w
                                                else c[:, -1].max())}

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> BudgetedDos:
        """The budgeted DoS of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return BudgetedDos(sc, batch)


MODEL = Plugin()
