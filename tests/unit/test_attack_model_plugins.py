"""Attack models are plug-ins: a new model is one module and one registry line (rsw_core.attack_models)."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pytest
from conftest import ROOT

from rsw_core import attack_models, attacks, scenario, stress
from rsw_core.attack_models.base import BoolArray, Kind, Nominal, Params, ParseContext
from rsw_core.fields import integer
from rsw_core.linalg import Array
from rsw_core.simulate import simulate

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario


# ---------------------------------------------------------------- a whole model, as its own file would hold it


@dataclass(frozen=True)
class PeriodicParams(Params):
    """period: every period-th step (k = period-1, 2 period-1, ...) is dropped, steps >= 1."""

    model: ClassVar[str] = "periodic_test"
    period: int


class PeriodicDos:
    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        p = sc.attack.dos
        assert isinstance(p, PeriodicParams)
        self.period, self.batch = p.period, batch

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        return np.full(self.batch, (k + 1) % self.period == 0, dtype=bool)


class PeriodicPlugin(Nominal):
    name = "periodic_test"
    kind: Kind = "dos"
    bernoulli = False
    params: tuple[str, ...] = ("period",)
    required: tuple[str, ...] = ("period",)
    units: Mapping[str, str] = {"period": "steps between drops"}
    summary = "drops every period-th packet (a test model)"

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> PeriodicParams:
        return PeriodicParams(period=integer(block["period"], f"{where}.period", 1))

    def note(self, attack: AttackSpec) -> str:
        p = attack.dos
        assert isinstance(p, PeriodicParams)
        return f"periodic DoS (every {p.period} steps)"

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> PeriodicDos:
        return PeriodicDos(sc, batch)


@pytest.fixture
def periodic() -> Iterator[None]:
    """The model's one registry line, undone after the test."""
    attack_models.DOS_MODELS["periodic_test"] = PeriodicPlugin()
    try:
        yield
    finally:
        del attack_models.DOS_MODELS["periodic_test"]


def with_dos(dos: dict[str, Any], steps: int = 60) -> scenario.Scenario:
    data = scenario.load("example3").to_dict()
    data["attack"]["dos"], data["steps"] = dos, steps
    return scenario.from_dict(data)


def test_a_registered_model_runs_through_the_simulator(periodic: None) -> None:
    sc = with_dos({"model": "periodic_test", "period": 4})
    assert sc.attack.dos == PeriodicParams(period=4)
    back = scenario.from_text(sc.to_yaml())
    assert back.attack == sc.attack and back.to_dict()["attack"]["dos"] == {"model": "periodic_test", "period": 4}
    t = simulate(sc, runs=3)
    expected = (np.arange(60) + 1) % 4 == 0
    assert np.array_equal(t.beta, np.broadcast_to(expected, (3, 60)))
    # Everything else of the run is the paper's channel: the deception flags are the default model's.
    assert np.array_equal(t.alpha, simulate(with_dos({"model": "bernoulli"}), runs=3).alpha)


def test_a_registered_model_is_validated_and_stressed(periodic: None) -> None:
    with pytest.raises(scenario.ScenarioError, match="is required with model periodic_test") as err:
        with_dos({"model": "periodic_test"})
    assert err.value.field == "attack.dos.period"
    with pytest.raises(scenario.ScenarioError) as err:
        with_dos({"model": "periodic_test", "period": 0})
    assert err.value.field == "attack.dos.period"
    with pytest.raises(scenario.ScenarioError, match="not a parameter of DoS model 'periodic_test'") as err:
        with_dos({"model": "periodic_test", "period": 2, "burst": 3})
    assert err.value.field == "attack.dos.burst"
    assert "periodic_test" in stress.models()
    res = stress.stress(scenario.load("example3"), "periodic_test", {"period": 5}, runs=4, steps=50,
                        with_monitor=False)
    assert res["attack"]["dos"] == {"model": "periodic_test", "period": 5}
    assert res["model_result"]["attack"]["dos_rate"] == pytest.approx(0.2)
    assert res["baseline_attack"].get("dos") is None  # the twin is the paper's Bernoulli DoS
    from rsw_cli.design_cli import attack_model_note

    assert "periodic DoS (every 5 steps)" in attack_model_note(with_dos({"model": "periodic_test", "period": 5}))


# ---------------------------------------------------------------- the built-in plug-ins keep the contract


@pytest.mark.parametrize(("kind", "name"), [(k, n) for k in attack_models.KINDS for n in attack_models.registry(k)])
def test_builtin_plugins_keep_the_contract(kind: Kind, name: str) -> None:
    model = attack_models.registry(kind)[name]
    assert model.name == name and model.kind == kind and model.summary
    assert set(model.required) <= set(model.params) and set(model.units) <= set(model.params)
    assert set(model.params) == set(model.units)  # every parameter says what it is and its unit
    # The docs' attack-model table has a row for the model naming each of its parameters.
    docs = "\n".join(p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))])
    row = re.search(rf"^\| `attack\.{kind}` \| `{name}`[^\n]*$", docs, re.M)
    assert row is not None, f"no docs row for attack.{kind} model {name}"
    for p in model.params:
        assert f"`{p}" in row.group(0), (name, p)


@pytest.mark.parametrize(("dos", "deception"), [
    ({"model": "gilbert_elliott", "burst": 3.0}, {"model": "replay", "record_from": 0, "window": 5, "start": 10}),
    ({"model": "budgeted", "window": 10, "max_intervals": 2, "max_steps": 4, "length": 2}, {"model": "bernoulli"}),
])
def test_processes_answer_in_the_batch_shape(dos: dict[str, Any], deception: dict[str, Any]) -> None:
    data = scenario.load("example3").to_dict()
    data["attack"]["dos"], data["attack"]["deception"] = dos, deception
    sc = scenario.from_dict(data)
    for batch in ((), (3,)):
        draws = attacks.draw_batch(1, 3, 20, sc.n_x) if batch else attacks.draw(1, 0, 20, sc.n_x)
        att = attacks.Attacker(sc, draws)
        for k in range(20):
            out = att.step(k, np.ones((*batch, sc.n_x)), np.ones(batch, dtype=np.int64))
            assert out.alpha.shape == batch and out.beta.shape == batch and out.x_a.shape == (*batch, sc.n_x)


def test_missing_parameters_are_named_at_once() -> None:
    with pytest.raises(scenario.ScenarioError) as err:
        with_dos({"model": "budgeted", "window": 10})
    assert err.value.field == "attack.dos.max_intervals"
    assert all(p in str(err.value) for p in ("max_intervals", "max_steps", "length"))
