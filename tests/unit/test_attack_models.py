"""Attack models beyond the paper: their statistics, budgets, determinism and validation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario_with

from rsw_core import attacks, scenario
from rsw_core.attack_models.gilbert_elliott import gilbert_elliott_probs
from rsw_core.linalg import sqnorm
from rsw_core.simulate import simulate

EYE_P = [[[1.0, 0.0], [0.0, 1.0]], [[2.0, 0.3], [0.3, 1.0]]]


def with_attack(name: str = "example3", steps: int | None = None, controller_P: object = None,
                **attack: object) -> scenario.Scenario:
    data = scenario.load(name).to_dict()
    data["attack"].update(attack)
    if steps is not None:
        data["steps"] = steps
    if controller_P is not None:
        data["controller"]["P"] = controller_P
    return scenario.from_dict(data)


def runs_of(flags: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of every maximal run of True in a 1-D bool array."""
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    d = np.diff(padded)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist(), strict=True))


def window_sums(flags: np.ndarray, w: int) -> np.ndarray:
    c = np.concatenate([np.zeros((*flags.shape[:-1], 1)), np.cumsum(flags, axis=-1)], axis=-1)
    return c[..., w:] - c[..., :-w]


@pytest.mark.parametrize("generator", ["ball", "sphere", "worst_case", "constant"])
@pytest.mark.parametrize("dependent", [False, True])
def test_default_attacker_is_the_papers_channel(generator: str, dependent: bool) -> None:
    """The pluggable Attacker with the default models gives exactly the legacy Bernoulli channel."""
    over: dict[str, object] = {"generator": generator, "dependent": dependent, "alpha_bar": 0.3, "beta_bar": 0.25}
    if generator == "constant":
        over["constant"] = [0.05, -0.02]
    sc = with_attack(**over)
    draws = attacks.draw_batch(5, 40, 200, 2)
    att = attacks.Attacker(sc, draws)
    x = np.random.default_rng(1).standard_normal((200, 40, 2))
    for k in range(200):
        new = att.step(k, x[k], np.ones(40, dtype=np.int64))
        old = attacks.channel(sc.attack, x[k], *draws.at(k))
        for f in ("alpha", "beta", "x_a", "measured", "delivered"):
            assert np.array_equal(getattr(new, f), getattr(old, f)), f


def test_gilbert_elliott_mean_rate_and_burst_length() -> None:
    beta, burst = 0.2, 6.0
    sc = with_attack(beta_bar=beta, dos={"model": "gilbert_elliott", "burst": burst}, steps=4000)
    t = simulate(sc, runs=100)
    n = t.beta.size
    assert abs(t.beta.mean() - beta) < 0.01, t.beta.mean()
    lengths = [ln for r in range(t.beta.shape[0]) for s0, ln in runs_of(t.beta[r]) if s0 > 0 and s0 + ln < 4000]
    assert abs(np.mean(lengths) - burst) < 0.15, np.mean(lengths)
    # Bursty, not Bernoulli: P(drop | last dropped) is 1 - 1/burst, far above beta.
    b = t.beta
    cond = (b[:, 1:] & b[:, :-1]).sum() / b[:, :-1].sum()
    assert abs(cond - (1 - 1 / burst)) < 0.01 and n > 0


def test_gilbert_elliott_with_geometric_burst_of_bernoulli_is_bernoulli() -> None:
    """burst = 1/(1-beta) makes both transition probabilities beta: the same flags as Bernoulli."""
    beta = 0.25
    ge = with_attack(beta_bar=beta, dos={"model": "gilbert_elliott", "burst": 1 / (1 - beta)}, steps=2000)
    be = with_attack(beta_bar=beta, steps=2000)
    assert np.array_equal(simulate(ge, runs=20).beta, simulate(be, runs=20).beta)
    assert gilbert_elliott_probs(0.1, 5.0) == pytest.approx((0.1 / 4.5, 0.8))


@pytest.mark.parametrize("placement", ["after_switch", "random"])
def test_budgeted_dos_respects_its_budget_in_every_window(placement: str) -> None:
    dos: dict[str, object] = {"model": "budgeted", "window": 40, "max_intervals": 2, "max_steps": 9, "length": 6,
                              "placement": placement}
    if placement == "random":
        dos["start_prob"] = 0.3
    sc = with_attack(dos=dos, steps=3000)
    t = simulate(sc, runs=30)
    b = t.beta
    assert window_sums(b, 40).max() <= 9
    starts = np.zeros_like(b)
    for r in range(b.shape[0]):
        for s0, ln in runs_of(b[r]):
            starts[r, s0] = True
            assert ln <= 2 * 6  # two back-to-back intervals may merge into one run, never more
    assert window_sums(starts, 40).max() <= 2
    assert b.mean() > 0.05  # it does attack


def test_budgeted_dos_after_switch_starts_on_switches_and_keeps_the_old_gain() -> None:
    sc = with_attack(dos={"model": "budgeted", "window": 20, "max_intervals": 1, "max_steps": 4, "length": 4},
                     steps=600)
    t = simulate(sc, runs=3)
    switch_steps = set(np.flatnonzero(t.sigma[0, 1:-1] != t.sigma[0, :-2]) + 1)
    found = runs_of(t.beta[0])
    assert found and {s0 for s0, _ in found} <= switch_steps
    # dwell 10 < window 20 allows one interval per two switches at most; each interval is 4 steps long
    assert all(ln == 4 for _, ln in found)
    for s0, ln in found:  # the controller kept the previous mode's gain through the interval
        assert np.all(t.sigma_bar[0, s0:s0 + ln] != t.sigma[0, s0:s0 + ln])


def test_replay_sends_the_recorded_window_cyclically() -> None:
    sc = with_attack(alpha_bar=0.0, beta_bar=0.0,
                     deception={"model": "replay", "record_from": 5, "window": 7, "start": 40, "duration": 30},
                     steps=100)
    t = simulate(sc, runs=4)
    alpha = t.alpha[0]
    assert np.flatnonzero(alpha).tolist() == list(range(40, 70))
    for k in range(40, 70):
        assert np.array_equal(t.x_a[:, k], t.x[:, 5 + (k - 40) % 7])
    # the replayed values are past true states, so the controller acted on them
    assert not np.allclose(t.x[:, 40:70], t.x_a[:, 40:70])


@pytest.mark.parametrize("augmented", [False, True])
def test_adaptive_deception_is_the_worst_direction_for_the_controllers_V(augmented: bool) -> None:
    """Against V(x) (P of size n_x) or the paper's V([x; xbar]) (2 n_x): no point of the sphere does better."""
    rng = np.random.default_rng(3)
    if augmented:
        L = rng.standard_normal((2, 4, 4))
        P = (L @ np.transpose(L, (0, 2, 1)) + 0.5 * np.eye(4)).tolist()
    else:
        P = EYE_P
    sc = with_attack(generator="adaptive", alpha_bar=1.0, beta_bar=0.0, gamma=0.2, controller_P=P)
    assert sc.P is not None
    mats = attacks.adaptive_matrices(sc)
    x = rng.standard_normal((50, 2))
    sigma = rng.integers(1, 3, 50)
    xa = attacks.adaptive_value(sc, mats, x, sigma, rng.standard_normal((50, 2)))
    assert np.allclose(np.sqrt(sqnorm(xa)), 0.2)
    th = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    circle = 0.2 * np.stack([np.cos(th), np.sin(th)], axis=1)
    for i in range(50):
        p = sigma[i] - 1
        A, BK, Pp = sc.A[p], sc.B[p] @ sc.K[p], sc.P[p]

        def V(v: np.ndarray, A: np.ndarray = A, BK: np.ndarray = BK, Pp: np.ndarray = Pp,
              xi: np.ndarray = x[i]) -> float:
            nxt = A @ xi + BK @ v
            arg = np.concatenate([nxt, v]) if augmented else nxt  # xtilde(k+1) = [x(k+1); xbar(k) = x_a]
            return float(arg @ Pp @ arg)

        best = max(V(c) for c in circle)
        assert V(xa[i]) >= best * (1 - 1e-6)  # the fixed-step ascent is within 1e-6 of the best
        worst_case = -0.2 * x[i] / np.linalg.norm(x[i])
        assert V(xa[i]) >= V(worst_case) - 1e-12


@pytest.mark.parametrize("attack", [
    {"dos": {"model": "gilbert_elliott", "burst": 4.0}},
    {"dos": {"model": "budgeted", "window": 30, "max_intervals": 2, "max_steps": 8, "length": 5}},
    {"dos": {"model": "budgeted", "window": 30, "max_intervals": 3, "max_steps": 8, "length": 3,
             "placement": "random", "start_prob": 0.2}},
    {"deception": {"model": "replay", "record_from": 0, "window": 25, "start": 50}},
    {"generator": "adaptive"},
])
@pytest.mark.parametrize("law", ["time", "mixed"])
def test_every_model_is_deterministic_and_batch_invariant(attack: dict[str, object], law: str) -> None:
    """Run r of a batch is bit-identical to run r alone: what the node graph reproduces step by step."""
    name = "example3" if law == "time" else "example3-mixed-feasible"
    data = scenario.load(name).to_dict()
    data["attack"].update(attack)
    data["controller"]["P"] = EYE_P
    data["steps"] = 150
    sc = scenario.from_dict(data)
    batch = simulate(sc, runs=6)
    again = simulate(sc, runs=6)
    for r in (0, 3, 5):
        one = simulate(sc, runs=1, first_run=r)
        for f in ("x", "u", "alpha", "beta", "x_a", "sigma", "sigma_bar"):
            assert np.array_equal(getattr(batch, f)[r], getattr(one, f)[0]), f
            assert np.array_equal(getattr(batch, f), getattr(again, f)), f


@pytest.mark.parametrize(("attack", "field", "text"), [
    ({"dos": {"model": "bursty"}}, "attack.dos.model", "must be one of"),
    ({"dos": {"model": "gilbert_elliott"}}, "attack.dos.burst", "required"),
    ({"dos": {"model": "gilbert_elliott", "burst": 0.5}}, "attack.dos.burst", "must be in"),
    ({"beta_bar": 0.9, "dos": {"model": "gilbert_elliott", "burst": 3.0}}, "attack.dos.burst", "must be in"),
    ({"dos": {"model": "gilbert_elliott", "burst": 3.0, "window": 4}}, "attack.dos.window", "not a parameter"),
    ({"dependent": True, "dos": {"model": "gilbert_elliott", "burst": 3.0}}, "attack.dependent", "dependent"),
    ({"dos": {"model": "budgeted", "window": 10, "max_intervals": 1, "length": 3}}, "attack.dos.max_steps",
     "required"),
    ({"dos": {"model": "budgeted", "window": 10, "max_intervals": 1, "max_steps": 11, "length": 3}},
     "attack.dos.max_steps", "must be an integer in"),
    ({"dos": {"model": "budgeted", "window": 10, "max_intervals": 1, "max_steps": 3, "length": 3,
              "placement": "random"}}, "attack.dos.start_prob", "required"),
    ({"deception": {"model": "replay", "record_from": 10, "window": 20, "start": 15}}, "attack.deception.start",
     "must be an integer in"),
    ({"deception": {"model": "replay", "record_from": 0, "window": 20, "start": 400}}, "attack.deception.start",
     "after the run"),
    ({"deception": {"window": 3}}, "attack.deception.window", "only a parameter"),
    ({"generator": "adaptive"}, "controller.P", "required"),
])
def test_bad_attack_models_name_the_field(attack: dict[str, object], field: str, text: str) -> None:
    with pytest.raises(scenario.ScenarioError, match=text) as err:
        with_attack(**attack)
    assert err.value.field == field


def test_attack_models_round_trip_through_the_scenario_file() -> None:
    sc = with_attack(dos={"model": "budgeted", "window": 30, "max_intervals": 2, "max_steps": 8, "length": 5},
                     deception={"model": "replay", "record_from": 0, "window": 25, "start": 50, "duration": 10},
                     controller_P=EYE_P)
    back = scenario.from_text(sc.to_yaml())
    assert back.attack == sc.attack and np.array_equal(back.P, sc.P)  # type: ignore[arg-type]
    assert scenario_with("example3").attack.dos.model == "bernoulli"
