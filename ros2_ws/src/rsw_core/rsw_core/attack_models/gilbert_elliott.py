"""Bursty DoS: a two-state (Gilbert-Elliott) Markov channel with mean drop rate attack.beta_bar."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from rsw_core.attack_models.base import BoolArray, Kind, Nominal, Params, ParseContext
from rsw_core.fields import ScenarioError, number
from rsw_core.linalg import Array

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario


@dataclass(frozen=True)
class GilbertElliottParams(Params):
    """burst: mean length of a drop burst, in steps (>= max(1, beta_bar / (1 - beta_bar)))."""

    model: ClassVar[str] = "gilbert_elliott"
    burst: float


def gilbert_elliott_probs(beta_bar: float, burst: float) -> tuple[float, float]:
    """(P(drop | last kept), P(drop | last dropped)) of the chain with mean rate beta_bar, mean burst `burst`.

    Bursts end with probability 1/burst, so their length is geometric with mean `burst`; the entry
    probability then follows from the stationary drop rate pi_bad = p / (p + 1/burst) = beta_bar.
    burst = 1/(1 - beta_bar) gives both probabilities beta_bar: the Bernoulli channel itself.
    """
    stay = 1.0 - 1.0 / burst
    enter = beta_bar / (burst * (1.0 - beta_bar))
    return enter, stay


class GilbertElliottDos:
    """Bursty DoS: a two-state Markov channel, dropping every packet in its bad state, started stationary."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        p = sc.attack.dos
        assert isinstance(p, GilbertElliottParams)
        self.beta_bar = sc.attack.beta_bar
        self.enter, self.stay = gilbert_elliott_probs(sc.attack.beta_bar, p.burst)
        self.prev = np.zeros(batch, dtype=bool)

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        """beta(k), shape batch: step 0 from the stationary rate, then the two-state chain."""
        u = uniform[..., 1]
        beta = u < self.beta_bar if k == 0 else np.where(self.prev, u < self.stay, u < self.enter)
        self.prev = np.asarray(beta)
        return beta


class Plugin(Nominal):
    """attack.dos: {model: gilbert_elliott, burst}."""

    name = "gilbert_elliott"
    kind: Kind = "dos"
    bernoulli = False
    params: tuple[str, ...] = ("burst",)
    required: tuple[str, ...] = ("burst",)
    units: Mapping[str, str] = {"burst": "mean burst length, steps"}
    summary = "bursty drops: a two-state Markov channel with mean rate attack.beta_bar and mean burst `burst`"

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> GilbertElliottParams:
        """burst [steps] >= max(1, beta_bar / (1 - beta_bar)), so the entry probability is at most 1."""
        beta = ctx.beta_bar
        if beta >= 1.0:
            raise ScenarioError("attack.beta_bar", "must be < 1 with DoS model gilbert_elliott (the good state "
                                                   "must be reachable)")
        least = max(1.0, beta / (1.0 - beta))
        return GilbertElliottParams(burst=number(block["burst"], f"{where}.burst", least))

    def note(self, attack: AttackSpec) -> str:
        """Mean rate and mean burst in words, for ``rsw design``."""
        p = attack.dos
        assert isinstance(p, GilbertElliottParams)
        return f"bursty DoS (Gilbert-Elliott, mean {attack.beta_bar}, mean burst {p.burst:g})"

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> GilbertElliottDos:
        """The Gilbert-Elliott DoS of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return GilbertElliottDos(sc, batch)


MODEL = Plugin()
