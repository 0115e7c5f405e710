"""Unit tests of the ROS-free core: scenarios, attacks, switching, control, simulator, bounds."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import scenario_with

from rsw_core import attacks, bounds, control, plant, scenario, switching
from rsw_core.simulate import simulate


def example(name: str = "example1", **over: object) -> scenario.Scenario:
    return scenario_with(name, **over)


def test_core_imports_no_rclpy() -> None:
    code = ("import sys, rsw_core.scenario, rsw_core.simulate, rsw_core.attacks, rsw_core.bounds, "
            "rsw_core.control, rsw_core.plant, rsw_core.switching; "
            "assert not any(m.startswith('rclpy') for m in sys.modules), 'rclpy imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", scenario.builtin_names())
def test_builtin_round_trips_through_yaml(name: str) -> None:
    sc = scenario.load(name)
    again = scenario.from_text(sc.to_yaml())
    assert again.to_dict() == sc.to_dict()
    assert sc.A.shape[0] == sc.B.shape[0] == sc.K.shape[0]


def test_example_data_is_the_papers() -> None:
    sc = scenario.load("example1")
    assert sc.A[0].tolist() == [[0.88, 0.23], [0.84, -0.47]]
    assert sc.K[1].tolist() == [[-1.6734, 1.9332], [0.0410, 0.1545]]
    sc3 = scenario.load("example3")
    assert sc3.n_u == 1 and sc3.K[1].tolist() == [[-4.3778, -2.5042]]
    assert sc3.sample_time == 0.1


@pytest.mark.parametrize(("mutate", "field"), [
    (lambda d: d["attack"].update(alpha_bar=1.5), "attack.alpha_bar"),
    (lambda d: d["attack"].update(beta_bar=-0.1), "attack.beta_bar"),
    (lambda d: d["attack"].update(gamma=-1), "attack.gamma"),
    (lambda d: d["attack"].update(dependent=True, alpha_bar=0.6, beta_bar=0.6), "attack.alpha_bar"),
    (lambda d: d["attack"].update(generator="laser"), "attack.generator"),
    (lambda d: d["attack"].update(alfa_bar=0.1), "attack.alfa_bar"),
    (lambda d: d["system"]["B"].pop(), "system.B"),
    (lambda d: d["controller"]["K"][0].pop(), "controller.K[0]"),
    (lambda d: d["system"]["A"][0][0].append(1.0), "system.A[0]"),
    (lambda d: d["system"]["A"][0][0].__setitem__(0, "x"), "system.A[0][0][0]"),
    (lambda d: d["system"]["A"][0][0].__setitem__(0, float("nan")), "system.A[0][0][0]"),
    (lambda d: d.update(x0=[1.0]), "x0"),
    (lambda d: d.update(steps=0), "steps"),
    (lambda d: d.update(stepz=10), "stepz"),
    (lambda d: d["switching"].update(dwell=3), "switching.dwell"),
    (lambda d: d["switching"].update(initial_mode=3), "switching.initial_mode"),
])
def test_invalid_scenarios_name_the_field(mutate, field: str) -> None:
    data = scenario.load("example1").to_dict()
    mutate(data)
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.from_dict(data)
    assert err.value.field == field, str(err.value)


def test_unknown_builtin_and_bad_yaml(tmp_path) -> None:
    with pytest.raises(scenario.ScenarioError, match="neither a built-in"):
        scenario.load("example9")
    bad = tmp_path / "bad.yaml"
    bad.write_text("system: [unclosed\n")
    with pytest.raises(scenario.ScenarioError, match="not valid YAML"):
        scenario.load(str(bad))
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(scenario.ScenarioError, match="empty"):
        scenario.load(str(empty))


def test_attack_rates_match_bernoulli_parameters() -> None:
    spec = example(attack__alpha_bar=0.3, attack__beta_bar=0.2).attack
    d = attacks.draw(7, 0, 200_000, 2)
    alpha, beta = attacks.flags(spec, d.uniform)
    n = alpha.size
    for est, p in ((alpha.mean(), 0.3), (beta.mean(), 0.2), ((alpha & beta).mean(), 0.06)):
        assert abs(est - p) < 5 * np.sqrt(p * (1 - p) / n)


def test_dependent_attacks_never_coincide() -> None:
    spec = example(attack__alpha_bar=0.4, attack__beta_bar=0.5, attack__dependent=True).attack
    d = attacks.draw(3, 0, 100_000, 2)
    alpha, beta = attacks.flags(spec, d.uniform)
    assert not np.any(alpha & beta)
    assert abs(alpha.mean() - 0.4) < 0.01 and abs(beta.mean() - 0.5) < 0.01


@pytest.mark.parametrize("generator", ["ball", "sphere", "worst_case", "constant"])
@pytest.mark.parametrize("bound_form", ["gamma", "gamma_squared"])
def test_deception_respects_bound(generator: str, bound_form: str) -> None:
    over: dict[str, object] = {"attack__generator": generator, "attack__bound_form": bound_form,
                               "attack__gamma": 0.5}
    if generator == "constant":
        over["attack__constant"] = [0.1, -0.05]
    spec = example(**over).attack
    d = attacks.draw(1, 0, 5000, 2)
    x = np.random.default_rng(0).standard_normal((5000, 2))
    xa = attacks.deception_value(spec, x, d.direction, d.radius)
    norms = np.linalg.norm(xa, axis=1)
    assert np.all(norms <= spec.bound * (1 + 1e-12))
    if generator in ("sphere", "worst_case"):
        assert np.allclose(norms, spec.bound)
    if generator == "worst_case":
        cos = np.sum(xa * x, axis=1) / (norms * np.linalg.norm(x, axis=1))
        assert np.allclose(cos, -1.0)
    if generator == "ball":  # uniform in the disc: P(r <= b/2) = 1/4 in 2-D
        assert abs(np.mean(norms <= spec.bound / 2) - 0.25) < 0.03


def test_periodic_and_random_schedules_respect_dwell() -> None:
    sw = example().switching
    sig = switching.time_schedule(sw, 2, 100, 0, 0)
    assert sig[:10].tolist() == [1] * 10 and sig[10:20].tolist() == [2] * 10
    rnd = example(switching={"kind": "random", "dwell": 9, "dwell_max": 13, "initial_mode": 2}).switching
    for run in range(20):
        s = switching.time_schedule(rnd, 3 if run % 2 else 2, 500, 11, run)
        changes = np.flatnonzero(np.diff(s)) + 1
        lengths = np.diff(np.concatenate([[0], changes]))
        assert s[0] == 2 and np.all(lengths >= 9) and np.all(lengths <= 13)
        assert set(np.unique(s)) <= {1, 2, 3}


def test_attack_free_loop_is_the_closed_loop() -> None:
    sc = example(attack__alpha_bar=0.0, attack__beta_bar=0.0)
    tr = simulate(sc, runs=1)
    x = sc.x0.copy()
    for k in range(sc.steps):
        p = tr.sigma[0, k] - 1
        x = (sc.A[p] + sc.B[p] @ sc.K[p]) @ x
        assert np.allclose(tr.x[0, k + 1], x, rtol=1e-9, atol=1e-12)
    assert not tr.held.any() and np.array_equal(tr.sigma_bar[0], tr.sigma[0, :-1])


def test_batch_runs_equal_single_runs_bitwise() -> None:
    sc = scenario.load("example3")
    batch = simulate(sc, runs=6)
    for r in (0, 3, 5):
        one = simulate(sc, runs=1, first_run=r)
        assert np.array_equal(one.x[0], batch.x[r]) and np.array_equal(one.u[0], batch.u[r])
        assert np.array_equal(one.sigma_bar[0], batch.sigma_bar[r])


def test_same_seed_same_runs_other_seed_other_runs() -> None:
    sc = scenario.load("example1")
    a, b, c = simulate(sc, runs=3), simulate(sc, runs=3), simulate(sc, runs=3, seed=sc.seed + 1)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.beta, b.beta)
    assert not np.array_equal(a.beta, c.beta)


def test_dos_holds_xbar_and_mode_and_causes_asynchrony() -> None:
    sc = example(attack__beta_bar=0.4)
    tr = simulate(sc, runs=20)
    K = sc.K
    for r in range(20):
        sbar, xbar = int(tr.sigma[r, 0]), sc.xbar0.copy()
        for k in range(sc.steps):
            if tr.beta[r, k]:
                assert tr.sigma_bar[r, k] == sbar
                assert np.array_equal(tr.u[r, k], control.feedback(K, np.int64(sbar), xbar))
            else:
                xbar = tr.x_a[r, k] if tr.alpha[r, k] else tr.x[r, k]
                sbar = int(tr.sigma[r, k])
                assert tr.sigma_bar[r, k] == tr.sigma[r, k]
    asynch = tr.sigma_bar != tr.sigma[:, :-1]
    assert asynch.any(), "no asynchronous step in 20 runs with beta_bar = 0.4"
    assert np.all(tr.beta[asynch]), "asynchrony without DoS"
    # every asynchronous stretch starts at a switch
    starts = asynch & ~np.concatenate([np.zeros((20, 1), bool), asynch[:, :-1]], axis=1)
    switched = np.concatenate([np.zeros((20, 1), bool), np.diff(tr.sigma[:, :-1], axis=1) != 0], axis=1)
    assert np.all(switched[starts])


def test_plant_step_matches_matrix_product() -> None:
    sc = scenario.load("example1")
    rng = np.random.default_rng(1)
    x, u = rng.standard_normal(2), rng.standard_normal(2)
    assert np.allclose(plant.step(sc.A, sc.B, np.int64(2), x, u), sc.A[1] @ x + sc.B[1] @ u)


def test_tau_d_star_formula_matches_example3() -> None:
    # Example 3 prints tau_d* = 7.9036 for rho_s = 0.1, rho_u = 0.4, beta_bar = 0.13, mu = 1.1
    assert bounds.tau_d_star(1.1, 0.13, 0.1, 0.4) == pytest.approx(7.9036, abs=1e-4)
    with pytest.raises(ValueError, match="c ="):
        bounds.mu_bar(1.1, 0.9, 0.1, 0.4)


def test_ms_x_and_chi_statistics() -> None:
    sc = scenario.load("example3")
    tr = simulate(sc, runs=50)
    assert np.allclose(tr.ms_x, np.mean(np.sum(tr.x**2, axis=2), axis=0))
    assert np.allclose(tr.chi, np.linalg.norm(tr.x.sum(axis=0), axis=1) / 50)


@pytest.mark.parametrize("name", ["example1", "example3", "example3-noisy"])
def test_simulator_batches_join_into_the_whole_study(name: str) -> None:
    """Runs split into batches (first_run) and joined equal one call for all runs, field by field (the
    cluster's simulator studies rely on it)."""
    from dataclasses import fields

    from rsw_core.simulate import Trajectories, simulate

    sc = scenario.load(name).with_overrides(steps=80)
    whole = simulate(sc, runs=11)
    joined = Trajectories.concat([simulate(sc, runs=4, first_run=0), simulate(sc, runs=4, first_run=4),
                                  simulate(sc, runs=3, first_run=8)])
    for f in fields(Trajectories):
        a, b = getattr(whole, f.name), getattr(joined, f.name)
        assert (a is None and b is None) or np.array_equal(a, b), f.name
