"""What an attack model is: the contracts every plug-in in rsw_core.attack_models fulfils.

A model owns one block of the scenario file (``attack.dos`` or ``attack.deception``), picked by its
``model`` key. Its plug-in says which parameters the block takes, validates them into a frozen
dataclass, writes them back, builds the per-step process that the attacker node and the simulator
both run through ``attacks.Attacker.step``, and tells ``rsw stress`` and ``rsw design`` what they need
to know about it. Like rosbags' storage plug-ins (a Protocol and a dict from name to plug-in), the
rest of rsw only ever goes through the registry in ``rsw_core.attack_models``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol

import numpy as np

from rsw_core.linalg import Array

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario

BoolArray = np.ndarray
Kind = Literal["dos", "deception"]


@dataclass(frozen=True)
class ParseContext:
    """What a model's validation may read from the rest of the scenario.

    Attributes:
        alpha_bar: attack.alpha_bar, the Bernoulli deception rate (probability per step).
        beta_bar: attack.beta_bar, the Bernoulli or mean DoS rate (probability per step).
        dependent: attack.dependent, one uniform split between both attacks.
        steps: the run's length in steps when it is already a valid integer, else None.
    """

    alpha_bar: float = 0.0
    beta_bar: float = 0.0
    dependent: bool = False
    steps: int | None = None


@dataclass(frozen=True)
class Params:
    """Base of every model's typed parameters: a frozen dataclass whose fields are the block's keys.

    ``model`` is a class constant (the block's ``model:`` value), so ``vars()`` holds only parameters.
    """

    model: ClassVar[str]

    def to_dict(self) -> dict[str, Any]:
        """The block as the scenario file writes it: model first, then every parameter that is set."""
        return {"model": self.model, **{f.name: getattr(self, f.name) for f in fields(self)
                                        if getattr(self, f.name) is not None}}


class DosProcess(Protocol):
    """Decides beta(k) from step k's uniforms and the mode sigma(k) the packet carries."""

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        """beta(k), shape batch: True where the packet of step k is dropped.

        Args:
            k: the step, 0..N-1, called in order once per step.
            sigma: (batch) int, the mode sigma(k) in the packet (1-based).
            uniform: (batch, 2) step k's uniforms in [0, 1) from the run's attack stream.
        """
        ...


class DeceptionProcess(Protocol):
    """Decides alpha(k) and x_a(k); may read (and remember) the true state x(k)."""

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        """(alpha(k), x_a(k)): shape batch, True where the state is replaced; (batch, n_x) false state.

        Args:
            k: the step, 0..N-1, called in order once per step.
            x: (batch, n_x) the true plant state x(k).
            sigma: (batch) int, the mode sigma(k) in the packet (1-based).
            uniform: (batch, 2) step k's uniforms in [0, 1).
            direction: (batch, n_x) standard normals, raw material of x_a.
            radius: (batch) radial fraction U^(1/n_x) of a uniform draw in the unit ball.
        """
        ...


class AttackModel(Protocol):
    """One attack model's plug-in: its scenario block, its process and what the tools need to know.

    Attributes:
        name: the block's ``model:`` value and the ``rsw stress --attack`` choice.
        kind: which block it owns, ``dos`` (attack.dos) or ``deception`` (attack.deception).
        bernoulli: whether its flags are the paper's Bernoulli draws (then attack.dependent may be true).
        params: the block's keys besides ``model``, which are also its ``rsw stress --param`` names.
        required: the parameters that must be given.
        units: one phrase per parameter saying what it is and its unit (used in errors and help).
        summary: one line saying what the model does (rsw stress --help, the docs' table).
    """

    name: str
    kind: Kind
    bernoulli: bool
    params: tuple[str, ...]
    required: tuple[str, ...]
    units: Mapping[str, str]
    summary: str

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> Params:
        """Validate the block (keys already checked against ``params``, required ones present).

        Raises:
            ScenarioError: naming ``where.<key>`` (or the attack field it conflicts with).
        """
        ...

    def note(self, attack: AttackSpec) -> str:
        """What this run's attack is, for ``rsw design``'s note ("" for the paper's model)."""
        ...

    def twin_rate(self, params: Params, nominal: float, measured: float) -> tuple[float, str | None]:
        """The rate of the Bernoulli twin ``rsw stress`` compares with, and a note when it is not nominal.

        Args:
            params: this model's parameters in the stressed scenario.
            nominal: the scenario's attack.beta_bar (DoS) or attack.alpha_bar (deception).
            measured: the fraction of steps the model attacked over all runs.
        """
        ...

    def stats(self, params: Params, flags: np.ndarray) -> dict[str, float]:
        """Model-specific figures (numbers; counts as int) for the stress result from (R, N) bool flags; may be {}."""
        ...


class DosModel(AttackModel, Protocol):
    """A plug-in for the attack.dos block."""

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> DosProcess:
        """A fresh process for one run (batch ()) or R runs ((R,)) of scenario ``sc``."""
        ...


class DeceptionModel(AttackModel, Protocol):
    """A plug-in for the attack.deception block."""

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> DeceptionProcess:
        """A fresh process for one run (batch ()) or R runs ((R,)) of scenario ``sc``."""
        ...


class Nominal:
    """Mixin for models whose Bernoulli twin runs at the scenario's nominal rate and that add no stats."""

    def twin_rate(self, params: Params, nominal: float, measured: float) -> tuple[float, str | None]:
        """The nominal rate, no note."""
        return nominal, None

    def stats(self, params: Params, flags: np.ndarray) -> dict[str, float]:
        """No extra figures."""
        return {}
