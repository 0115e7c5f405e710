"""The paper's deception: alpha(k) i.i.d. Bernoulli with P = attack.alpha_bar, x_a from attack.generator."""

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
class BernoulliDeceptionParams(Params):
    """No parameters of its own: the rate is attack.alpha_bar, the value attack.generator's."""

    model: ClassVar[str] = "bernoulli"


class BernoulliDeception:
    """The paper's deception: alpha(k) i.i.d. with P = alpha_bar, x_a from the scenario's generator."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        self.sc = sc
        self.mats = attacks.adaptive_matrices(sc) if sc.attack.generator == "adaptive" else None

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        """(alpha(k), x_a(k)) of the DeceptionProcess contract: the Bernoulli flag and the generator's value."""
        spec = self.sc.attack
        alpha = attacks.alpha_flag(spec, uniform)
        if self.mats is not None:
            return alpha, attacks.adaptive_value(self.sc, self.mats, x, sigma, direction)
        return alpha, attacks.deception_value(spec, x, direction, radius)

    def step_one(self, k: int, x: list[float], sigma: int, uniform: list[float], direction: list[float],
                 radius: float) -> tuple[bool, list[float]]:
        """`step` for one run as Python floats (attacks.Attacker.step_one): the same values."""
        spec = self.sc.attack
        alpha = uniform[0] < spec.alpha_bar
        if self.mats is not None:  # the ascent has no float form: arrays, converted
            v = attacks.adaptive_value(self.sc, self.mats, np.asarray(x, np.float64),
                                       np.int64(sigma), np.asarray(direction, np.float64))  # type: ignore[arg-type]
            return alpha, v.tolist()
        return alpha, attacks.deception_value_one(spec, x, direction, radius)


class Plugin(Nominal):
    """attack.deception: {model: bernoulli}, or no deception block at all."""

    name = "bernoulli"
    kind: Kind = "deception"
    bernoulli = True
    params: tuple[str, ...] = ()
    required: tuple[str, ...] = ()
    units: Mapping[str, str] = {}
    summary = "the paper's i.i.d. false data at rate attack.alpha_bar, ||x_a|| within the bound (the default)"

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> BernoulliDeceptionParams:
        """No keys to validate: the rate and the value come from the attack section."""
        return BernoulliDeceptionParams()

    def note(self, attack: AttackSpec) -> str:
        """The paper's own model needs no note."""
        return ""

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> BernoulliDeception:
        """The Bernoulli deception of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return BernoulliDeception(sc, batch)


MODEL = Plugin()
