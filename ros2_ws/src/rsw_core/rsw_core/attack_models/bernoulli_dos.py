"""The paper's DoS: beta(k) i.i.d. Bernoulli with P(beta(k) = 1) = attack.beta_bar. The default."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from rsw_core import attacks
from rsw_core.attack_models.base import BoolArray, Kind, Nominal, Params, ParseContext
from rsw_core.linalg import Array

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario


@dataclass(frozen=True)
class BernoulliDosParams(Params):
    """No parameters of its own: the rate is attack.beta_bar (probability per step)."""

    model: ClassVar[str] = "bernoulli"


class BernoulliDos:
    """The paper's DoS: beta(k) i.i.d. with P = beta_bar (dependent: disjoint from alpha's draw)."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        self.spec = sc.attack

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        """beta(k), shape batch: the Bernoulli drop of the DosProcess contract."""
        return attacks.beta_flag(self.spec, uniform)

    def step_one(self, k: int, sigma: int, uniform: list[float]) -> bool:
        """`step` for one run as Python floats (attacks.Attacker.step_one): the same comparisons."""
        spec = self.spec
        if spec.dependent:
            return spec.alpha_bar <= uniform[0] < spec.alpha_bar + spec.beta_bar
        return uniform[1] < spec.beta_bar


class Plugin(Nominal):
    """attack.dos: {model: bernoulli}, or no dos block at all."""

    name = "bernoulli"
    kind: Kind = "dos"
    bernoulli = True
    params: tuple[str, ...] = ()
    required: tuple[str, ...] = ()
    units: Mapping[str, str] = {}
    summary = "the paper's i.i.d. drops at rate attack.beta_bar (the default)"

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> BernoulliDosParams:
        """No keys to validate: the rate is attack.beta_bar."""
        return BernoulliDosParams()

    def note(self, attack: AttackSpec) -> str:
        """The paper's own model needs no note."""
        return ""

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> BernoulliDos:
        """The Bernoulli DoS of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return BernoulliDos(sc, batch)


MODEL = Plugin()
