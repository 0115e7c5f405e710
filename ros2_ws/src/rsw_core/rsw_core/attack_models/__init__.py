"""Attack models as plug-ins: one module per model, one registry line each.

A new model is one file in this package, holding its typed parameters (a frozen ``Params``
dataclass), its validation, its per-step process and its plug-in (see ``base.AttackModel``), plus
its line in ``DOS_MODELS`` or ``DECEPTION_MODELS`` below. The scenario parser, ``attacks.Attacker``,
``rsw stress`` and ``rsw design`` reach models only through these registries.

The deception *generators* (ball, sphere, worst_case, constant, adaptive: the value x_a of the
Bernoulli deception) are not models; they stay in ``rsw_core.attacks``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rsw_core.attack_models import bernoulli_deception, bernoulli_dos, budgeted, gilbert_elliott, replay, stealthy
from rsw_core.attack_models.base import (
    AttackModel,
    DeceptionModel,
    DeceptionProcess,
    DosModel,
    DosProcess,
    Kind,
    Params,
    ParseContext,
)
from rsw_core.fields import ScenarioError, choice, keys

__all__ = [
    "DECEPTION_MODELS",
    "DEFAULT",
    "DOS_MODELS",
    "AttackModel",
    "DeceptionModel",
    "DeceptionProcess",
    "DosModel",
    "DosProcess",
    "Kind",
    "Params",
    "ParseContext",
    "block_to_dict",
    "default_params",
    "model_of",
    "parse_block",
    "registry",
]

DEFAULT = "bernoulli"  # the paper's model of either kind; a scenario without the block gets it

DOS_MODELS: dict[str, DosModel] = {
    "bernoulli": bernoulli_dos.MODEL,
    "gilbert_elliott": gilbert_elliott.MODEL,
    "budgeted": budgeted.MODEL,
}
DECEPTION_MODELS: dict[str, DeceptionModel] = {
    "bernoulli": bernoulli_deception.MODEL,
    "replay": replay.MODEL,
    "stealthy": stealthy.MODEL,
}

KINDS: tuple[Kind, ...] = ("dos", "deception")
_LABEL: dict[Kind, str] = {"dos": "DoS", "deception": "deception"}


def registry(kind: Kind) -> Mapping[str, AttackModel]:
    """The plug-ins of one block, by model name, in the order they are documented."""
    return DOS_MODELS if kind == "dos" else DECEPTION_MODELS


def model_of(kind: Kind, params: Params) -> AttackModel:
    """The plug-in that parsed ``params``."""
    return registry(kind)[params.model]


def parse_block(kind: Kind, data: Any, ctx: ParseContext) -> Params:
    """Validate attack.<kind> (a mapping with ``model`` and that model's parameters) into its Params.

    The checks every model shares are made here, in this order: the block's keys (any model's),
    the model's name, the keys against the chosen model's parameters, attack.dependent (only
    Bernoulli models can share one draw), and the required parameters (all missing ones named at
    once); the model's own plug-in then checks the values.

    Raises:
        ScenarioError: naming the dotted field, e.g. attack.dos.window.
    """
    where, label, models = f"attack.{kind}", _LABEL[kind], registry(kind)
    allowed = {"model"}.union(*(m.params for m in models.values()))
    block = keys(data, where, allowed, set())
    name = choice(block.get("model", DEFAULT), f"{where}.model", tuple(models))
    model = models[name]
    for key in block:
        if key != "model" and key not in model.params:
            own = ", ".join(model.params) or "none"
            owners = ", ".join(repr(n) for n, m in models.items() if key in m.params)
            raise ScenarioError(f"{where}.{key}", f"is not a parameter of {label} model {name!r} (its parameters: "
                                                  f"{own}); it is only a parameter of {label} model {owners}")
    if ctx.dependent and not model.bernoulli:
        raise ScenarioError("attack.dependent", f"dependent attacks split one Bernoulli draw; {label} model "
                                                f"{name!r} needs attack.dependent: false")
    missing = [key for key in model.required if key not in block]
    if missing:
        what = "; ".join(f"{key}: {model.units[key]}" if key in model.units else key for key in missing)
        raise ScenarioError(f"{where}.{missing[0]}", f"is required with model {name} (missing {what})")
    return model.parse(block, where, ctx)


def block_to_dict(kind: Kind, params: Params) -> dict[str, Any] | None:
    """attack.<kind> as the scenario file writes it; None for the default model (the block is left out)."""
    return None if params.model == DEFAULT else params.to_dict()


def default_params(kind: Kind) -> Params:
    """The default model's parameters (a scenario without the block)."""
    return registry(kind)[DEFAULT].parse({}, f"attack.{kind}", ParseContext())
