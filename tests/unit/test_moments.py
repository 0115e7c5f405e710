"""Exact moments (rsw_core.moments) against large Monte Carlo, a closed form, and what they refuse."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rsw_core import moments, scenario
from rsw_core.linalg import sqnorm
from rsw_core.simulate import simulate
from rsw_core.stress import bounded_sq

RUNS = 4000
STEPS = 40
# Largest |exact - MC| allowed, in standard errors of the MC mean, over all k (fixed seeds, so no flakes).
Z = 5.0


def make(name: str = "example1", attack: dict[str, Any] | None = None, switching: dict[str, Any] | None = None,
         controller: dict[str, Any] | None = None) -> scenario.Scenario:
    data = scenario.load(name).to_dict()
    data["attack"].update(attack or {})
    data["switching"].update(switching or {})
    data["controller"].update(controller or {})
    data["steps"] = STEPS
    data.pop("stated", None)  # short dwells on purpose: they switch often within STEPS
    return scenario.from_dict(data)


def three_modes() -> dict[str, Any]:
    """example3 with a third mode (the first one, transposed), so random dwell picks among two others."""
    data = scenario.load("example3").to_dict()
    data.pop("stated", None)
    A, B, K = data["system"]["A"], data["system"]["B"], data["controller"]["K"]
    data["system"]["A"] = [*A, np.array(A[0]).T.tolist()]
    data["system"]["B"] = [*B, B[1]]
    data["controller"]["K"] = [*K, K[0]]
    return data


def assert_within(exact: np.ndarray, samples: np.ndarray, what: str) -> None:
    """exact (N+1,) against the mean of samples (R, N+1) within Z standard errors at every k."""
    mc = samples.mean(axis=0)
    se = samples.std(axis=0, ddof=1) / np.sqrt(samples.shape[0])
    z = np.maximum(np.abs(exact - mc) - 1e-9 * np.abs(exact), 0.0) / np.maximum(se, 1e-15)
    assert z.max() < Z, f"{what}: |exact - MC| reaches {z.max():.2f} standard errors at k = {int(z.argmax())}"


# Light-tailed cases: under long DoS bursts with unstable open-loop modes (example1) ||x||^2 is heavy
# tailed and its Monte Carlo mean converges far slower than its standard error says.
CASES = {
    "independent-ball": make(attack={"alpha_bar": 0.3, "beta_bar": 0.1, "gamma": 0.8}, switching={"dwell": 4}),
    "dependent-sphere": make("example3", attack={"alpha_bar": 0.35, "beta_bar": 0.3, "gamma": 0.6, "dependent": True,
                                                 "generator": "sphere"}, switching={"dwell": 3}),
    "constant-gamma_squared": make(attack={"alpha_bar": 0.4, "beta_bar": 0.2, "gamma": 0.9, "generator": "constant",
                                           "constant": [0.6, -0.3], "bound_form": "gamma_squared"},
                                   switching={"dwell": 5}, controller={"xbar0": [0.5, 0.4]}),
    "gilbert_elliott": make("example3", attack={"alpha_bar": 0.3, "beta_bar": 0.3, "gamma": 0.6,
                                                "dos": {"model": "gilbert_elliott", "burst": 4.0}},
                            switching={"dwell": 4}),
    "example3-ball": make("example3", attack={"alpha_bar": 0.3, "beta_bar": 0.4, "gamma": 0.5}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_exact_equals_monte_carlo(case: str) -> None:
    sc = CASES[case]
    ex = moments.curves(sc)
    t = simulate(sc, runs=RUNS)
    assert_within(ex.ms_x, sqnorm(t.x), f"{case} E||x||^2")
    assert_within(ex.ms_xtilde, bounded_sq(sc, t), f"{case} E||xtilde||^2")
    for i in range(sc.n_x):
        assert_within(ex.mean_x[:, i], t.x[:, :, i], f"{case} E[x_{i}]")
    assert ex.ms_x[0] == pytest.approx(float(sqnorm(sc.x0)))


def test_constant_generator_has_a_nonzero_mean() -> None:
    """The constant x_a pulls E[x] away from 0; the exact mean sees it (checked against MC above)."""
    ex = moments.curves(CASES["constant-gamma_squared"])
    assert np.abs(ex.mean_x[-1]).max() > 1e-2


@pytest.mark.parametrize("kind", ["two-modes", "three-modes-gilbert_elliott"])
def test_random_dwell_equals_monte_carlo(kind: str) -> None:
    if kind == "two-modes":
        sc = make("example3", attack={"alpha_bar": 0.3, "beta_bar": 0.3, "gamma": 0.6},
                  switching={"kind": "random", "dwell": 2, "dwell_max": 5})
    else:
        data = three_modes()
        data["attack"].update(alpha_bar=0.25, beta_bar=0.3, gamma=0.8, dos={"model": "gilbert_elliott", "burst": 3.0})
        data["switching"].update(kind="random", dwell=2, dwell_max=4)
        data["steps"] = STEPS
        sc = scenario.from_dict(data)
    ex = moments.curves(sc)
    t = simulate(sc, runs=RUNS)
    assert_within(ex.ms_x, sqnorm(t.x), f"{kind} E||x||^2")
    assert_within(ex.ms_xtilde, bounded_sq(sc, t), f"{kind} E||xtilde||^2")
    ss = moments.steady_state(sc)
    assert ss.stable and ss.period == 1
    long = moments.curves(sc, steps=3000)
    assert long.ms_xtilde[-1] == pytest.approx(ss.sup_ms_xtilde, rel=1e-6)


def scalar(a: float, k: float, alpha: float, gamma: float, x0: float, xbar0: float) -> scenario.Scenario:
    return scenario.from_dict({
        "name": "scalar", "system": {"A": [[[a]]], "B": [[[1.0]]]},
        "controller": {"K": [[[k]]], "xbar0": [xbar0]},
        "attack": {"alpha_bar": alpha, "beta_bar": 0.0, "gamma": gamma, "generator": "ball",
                   "bound_form": "gamma_squared"},
        "switching": {"dwell": 3}, "x0": [x0], "steps": 30})


def test_scalar_closed_form() -> None:
    """1-D, no DoS: x(k+1) = a x + K xbar, xbar = x w.p. 1 - alpha, else x_a uniform in [-r, r] (r = gamma^2).

    E x(k+1)^2 = lam E x(k)^2 + c with lam = (1 - alpha)(a + K)^2 + alpha a^2, c = alpha K^2 r^2 / 3 (the
    cross term vanishes: E x_a = 0, x_a independent of x), so E x(k)^2 = lam^k s0 + c (1 - lam^k)/(1 - lam);
    E xbar(k-1)^2 = (1 - alpha) E x(k-1)^2 + alpha r^2 / 3.
    """
    a, k, alpha, gamma, x0, xbar0 = 0.9, -0.5, 0.3, 0.5, 2.0, -1.0
    sc = scalar(a, k, alpha, gamma, x0, xbar0)
    ex = moments.curves(sc)
    r2 = gamma**4 / 3.0
    lam, c = (1 - alpha) * (a + k) ** 2 + alpha * a**2, alpha * k**2 * r2
    kk = np.arange(31)
    s = lam**kk * x0**2 + c * (1 - lam**kk) / (1 - lam)
    np.testing.assert_allclose(ex.ms_x, s, rtol=1e-12)
    xt = s.copy()
    xt[0] += xbar0**2
    xt[1:] += (1 - alpha) * s[:-1] + alpha * r2
    np.testing.assert_allclose(ex.ms_xtilde, xt, rtol=1e-12)
    ss = moments.steady_state(sc)
    s_inf = c / (1 - lam)
    assert ss.stable and ss.ms_radius == pytest.approx(lam**ss.period, rel=1e-9)
    np.testing.assert_allclose(ss.ms_x, s_inf, rtol=1e-10)
    assert ss.sup_ms_xtilde == pytest.approx(s_inf + (1 - alpha) * s_inf + alpha * r2, rel=1e-10)


def test_periodic_steady_state_is_the_limit_of_the_recursion() -> None:
    sc = scenario.load("example3")
    ss = moments.steady_state(sc)
    assert ss.stable and ss.period == 20 and ss.ms_xtilde is not None
    long = moments.curves(sc, steps=4000)
    np.testing.assert_allclose(long.ms_xtilde[4000 - 20 * 10:4000 - 20 * 9], ss.ms_xtilde, rtol=1e-9)
    assert ss.sup_ms_xtilde == pytest.approx(float(ss.ms_xtilde.max()))


def test_unstable_loop_has_no_steady_state() -> None:
    sc = make(attack={"alpha_bar": 0.1, "beta_bar": 0.97, "gamma": 0.1})
    ss = moments.steady_state(sc)
    assert not ss.stable and ss.ms_radius >= 1.0 and ss.ms_xtilde is None
    assert moments.versus_psi(sc.with_overrides(), ss)["sup_ms_xtilde"] is None


@pytest.mark.parametrize(("name", "change", "field"), [
    ("example3-mixed", {}, "switching.law"),
    ("example3", {"attack": {"generator": "worst_case"}}, "attack.generator"),
    ("example3", {"attack": {"deception": {"model": "replay", "record_from": 0, "window": 5, "start": 10}}},
     "attack.deception.model"),
    ("example3", {"attack": {"dos": {"model": "budgeted", "window": 20, "max_intervals": 2, "max_steps": 6,
                                     "length": 3}}}, "attack.dos.model"),
])
def test_refuses_what_it_cannot_cover(name: str, change: dict[str, Any], field: str) -> None:
    data = scenario.load(name).to_dict()
    for section, values in change.items():
        data[section].update(values)
    sc = scenario.from_dict(data)
    with pytest.raises(moments.NotCovered) as err:
        moments.curves(sc)
    assert err.value.field == field and "rsw simulate" in str(err.value)


def test_ball_and_sphere_second_moments_match_the_draws() -> None:
    """E[x_a x_a^T] of the generators against the simulator's own draws in 3-D."""
    from rsw_core import attacks

    d = attacks.draw(3, 0, 200_000, 3)
    for gen in ("ball", "sphere"):
        spec = scenario.AttackSpec(0.5, 0.0, 0.7, generator=gen)
        xa = attacks.deception_value(spec, np.zeros((200_000, 3)), d.direction, d.radius)
        mean, cov = moments.xa_moments(spec, 3)
        np.testing.assert_allclose(xa.T @ xa / len(xa), cov, atol=4e-3)
        np.testing.assert_allclose(xa.mean(axis=0), mean, atol=4e-3)


def test_cli_moments_json_and_refusal(capsys: pytest.CaptureFixture[str], tmp_path: Any) -> None:
    import json

    from rsw_cli import cli

    png = tmp_path / "m.png"
    assert cli.main(["moments", "example3", "--steps", "60", "--psi", "0.07", "--json", "--plot", str(png)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res["ms_xtilde"]) == 61 and res["psi"] == 0.07 and png.stat().st_size > 0
    ss = res["steady_state"]
    assert res["psi_over_sup"] == pytest.approx(0.07 / ss["sup_ms_xtilde"]) and res["psi_holds"] is True
    assert cli.main(["moments", "example3-mixed", "--no-psi"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "switching.law" in err and "rsw simulate" in err


def test_sweep_exact_puts_the_truth_beside_psi(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from rsw_cli import cli

    assert cli.main(["sweep", "example3", "--param", "gamma", "--values", "0.1,0.2", "--exact", "--json",
                     "--no-progress"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    for row in rows:
        data = scenario.load("example3").to_dict()
        data["attack"]["gamma"] = row["gamma"]
        truth = moments.steady_state(scenario.from_dict(data)).sup_ms_xtilde
        assert row["exact_sup_ms_xtilde"] == pytest.approx(truth, rel=1e-12)
        assert row["psi"] is not None and row["psi_over_exact"] == pytest.approx(row["psi"] / truth)
        assert {"feasible", "eps", "psi", "ell", "tau_d_star", "seconds"} <= set(row)
    # psi and the truth both scale with gamma^2 (x_a's second moment): their ratio does not move
    assert rows[0]["psi_over_exact"] == pytest.approx(rows[1]["psi_over_exact"], rel=1e-6)


def test_steady_state_follows_the_initial_mode() -> None:
    """Phase 0 of the cycle is k = 0 mod period, which starts in switching.initial_mode."""
    data = scenario.load("example3").to_dict()
    data["switching"]["initial_mode"] = 2
    sc = scenario.from_dict(data)
    ss = moments.steady_state(sc)
    long = moments.curves(sc, steps=2000)
    assert ss.ms_x is not None
    np.testing.assert_allclose(long.ms_x[2000 - 20 * 5:2000 - 20 * 4], ss.ms_x, rtol=1e-9)
