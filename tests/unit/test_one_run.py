"""One run as Python floats (the nodes' `step_one` paths) equals its row of the vectorized simulator, bit for bit.

The nodes step one run with Python floats (issue 15: numpy on length-2 arrays cost about 1 us an
operation); the simulator steps R runs with arrays. This drives the very calls the plant, attacker and
controller nodes make, in the order they make them, without ROS, and compares every step's values.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import pytest

from rsw_core import attacks, control, detection, linalg, noise, plant, supervisor, switching
from rsw_core import scenario as scn
from rsw_core.simulate import simulate

EYE_P = [[[1.0, 0.0], [0.0, 1.0]], [[2.0, 0.3], [0.3, 1.0]]]
VARIANTS: list[dict[str, Any]] = [
    {"generator": "sphere"}, {"generator": "worst_case"}, {"generator": "constant", "constant": [0.1, -0.05]},
    {"generator": "adaptive"}, {"dependent": True, "alpha_bar": 0.3, "beta_bar": 0.3},
    {"dos": {"model": "gilbert_elliott", "burst": 4.0}},
    {"dos": {"model": "budgeted", "window": 30, "max_intervals": 3, "max_steps": 8, "length": 3,
             "placement": "random", "start_prob": 0.2}},
    {"deception": {"model": "replay", "record_from": 0, "window": 25, "start": 50}},
]


def cases() -> list[tuple[str, scn.Scenario]]:
    out = [(name, scn.load(name)) for name in scn.builtin_names()]
    for i, attack in enumerate(VARIANTS):
        for base in ("example3", "example3-mixed-feasible"):
            data = scn.load(base).to_dict()
            data["attack"].update(attack)
            data["controller"]["P"] = EYE_P
            data["steps"] = 200
            out.append((f"{base}+{i}", scn.from_dict(data)))
    noisy = scn.load("example3-noisy")
    data = noisy.to_dict()
    data["attack"]["beta_bar"] = 0.0
    quiet = scn.from_dict(data)
    from rsw_core import detect

    det = detect.make("cusum", 9.0, quiet.n_x, 10, detect.cusum_bias(quiet.n_x))
    out.append(("stealthy", detection.attacked(detection.attack_free(quiet), quiet, "stealthy", det, 50)))
    return out


def node_run(sc: scn.Scenario, r: int, steps: int) -> dict[str, list[Any]]:
    """The three nodes' calls for run r, as their code makes them, one step at a time."""
    n = sc.n_x
    att = attacks.Attacker(sc, attacks.draw(sc.seed, r, steps, n))
    sigma = switching.time_schedule(sc.switching, sc.n_modes, steps, sc.seed, r)
    nz = noise.Noise(sc.noise, sc.seed, r, None, steps, n)
    sup = sc.supervisor_spec()
    st = supervisor.initial(sup, sc.switching.initial_mode, ()) if sup else None
    strategy = 1 if st is None else int(st.strategy)
    A, B, K = sc.A.tolist(), sc.B.tolist(), sc.K.tolist()
    x: list[float] = sc.x0.tolist()
    xbar: list[float] = sc.xbar0.tolist()
    sbar = int(sc.switching.initial_mode)
    out: dict[str, list[Any]] = {f: [] for f in ("x", "u", "x_a", "alpha", "beta", "sigma_bar", "sigma")}
    for k in range(steps + 1):
        if sup is not None and st is not None:  # the plant node's _publish
            st = supervisor.step(sup, st, np.asarray(x), k)
            sigma[k], strategy = int(st.mode), int(st.strategy)
        mode = int(sigma[k])
        out["x"].append(x)
        out["sigma"].append(mode)
        if k == steps:
            break
        y = nz.sensed(k, cast(np.ndarray, np.int64(mode)), np.asarray(x))
        ch = att.step_one(k, np.asarray(y, np.float64).tolist(), mode)  # the attacker node
        # The controller node: a lost-slot notice carries mode 0 and strategy 0.
        xbar, sbar, u = control.step_one(K, sc.strategy_law, ch.delivered, ch.measured if ch.delivered else xbar,
                                         mode if ch.delivered else 0, strategy if ch.delivered else 0, xbar, sbar)
        w = nz.process(k, cast(np.ndarray, np.int64(mode)))
        x = plant.step_one(A, B, mode, x, u, None if w is None else w.tolist())  # the plant node's _advance
        out["u"].append(u)
        out["x_a"].append(ch.x_a)
        out["alpha"].append(ch.alpha)
        out["beta"].append(ch.beta)
        out["sigma_bar"].append(sbar)
    return out


@pytest.mark.parametrize(("name", "sc"), cases(), ids=[c[0] for c in cases()])
def test_one_run_as_floats_equals_the_simulator(name: str, sc: scn.Scenario) -> None:
    steps = min(sc.steps, 200)
    batch = simulate(sc, runs=4, steps=steps)
    for r in (0, 3):
        one = node_run(sc, r, steps)
        assert np.array_equal(np.array(one["x"]), batch.x[r]), "x"
        assert np.array_equal(np.array(one["u"]), batch.u[r]), "u"
        assert np.array_equal(np.array(one["alpha"]), batch.alpha[r]), "alpha"
        assert np.array_equal(np.array(one["beta"]), batch.beta[r]), "beta"
        assert np.array_equal(np.array(one["sigma"]), batch.sigma[r]), "sigma"
        assert np.array_equal(np.array(one["sigma_bar"]), batch.sigma_bar[r]), "sigma_bar"
        a = batch.alpha[r]
        assert np.array_equal(np.array(one["x_a"])[a], batch.x_a[r][a]), "x_a where deceived"
        assert all(type(v) is float for v in one["x"][-1] + one["u"][-1]), "Python floats, not numpy scalars"


def test_component_sums_equal_matvec_in_every_batch_shape() -> None:
    g = np.random.default_rng(7)
    m, v = g.standard_normal((3, 3, 4)), g.standard_normal((3, 4))
    rows = linalg.cmatvec(m[1].tolist(), v[1].tolist())
    assert rows == linalg.matvec(m[1], v[1]).tolist() == linalg.matvec(m, v)[1].tolist()
    assert linalg.csqnorm(v[2].tolist()) == float(linalg.sqnorm(v)[2])
    assert np.array_equal(linalg.modal(m, np.array([2, 1, 3])), m[[1, 0, 2]])
    assert np.array_equal(linalg.modal(m, np.int64(3)), m[2])


@pytest.mark.parametrize(("n_x", "n_u"), [(2, 1), (2, 2), (3, 1), (1, 1)])
def test_written_out_component_sums_equal_matvec_bit_for_bit(n_x: int, n_u: int) -> None:
    """cmatvec, caffine, csqnorm and csqdist write the paper's sizes out (issue 15): on those sizes and
    others, as floats and on batch arrays, the same doubles as matvec and sqnorm (signed zeros included)."""
    g = np.random.default_rng(n_x * 10 + n_u)
    for _ in range(200):
        A, B = g.standard_normal((n_x, n_x)), g.standard_normal((n_x, n_u))
        K = g.standard_normal((n_u, n_x))
        x, w, u = g.standard_normal(n_x), g.standard_normal(n_x), g.standard_normal(n_u)
        x[g.random(n_x) < 0.2] = -0.0
        want = linalg.matvec(A, x) + linalg.matvec(B, u)
        got = linalg.caffine(A.tolist(), x.tolist(), B.tolist(), u.tolist())
        assert np.array_equal(np.array(got), want) and np.array_equal(np.signbit(got), np.signbit(want))
        assert np.array_equal(np.array(linalg.cmatvec(K.tolist(), x.tolist())), linalg.matvec(K, x))
        assert linalg.csqnorm(x.tolist()) == float(linalg.sqnorm(x))
        assert linalg.csqdist(x.tolist(), w.tolist()) == float(linalg.sqnorm(x - w))
    # Components as arrays of a batch shape (the monitor's batch path): each run's row, the same doubles.
    X, U = g.standard_normal((5, n_x)), g.standard_normal((5, n_u))
    rows = linalg.caffine([[A[i, j] for j in range(n_x)] for i in range(n_x)], [X[:, j] for j in range(n_x)],
                          [[B[i, j] for j in range(n_u)] for i in range(n_x)], [U[:, j] for j in range(n_u)])
    assert np.array_equal(np.stack(rows, axis=-1), linalg.matvec(A, X) + linalg.matvec(B, U))


@pytest.mark.parametrize("name", ["example1", "example3-mixed", "example3-noisy"])
def test_blocks_of_runs_equal_one_batch(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """simulate steps a large batch block by block (simulate.BLOCK_RUNS): the same numbers as one block."""
    from rsw_core import simulate as sim

    sc = scn.load(name)
    whole = simulate(sc, runs=23, steps=120, first_run=4)
    monkeypatch.setattr(sim, "BLOCK_RUNS", 5)
    blocks = simulate(sc, runs=23, steps=120, first_run=4)
    for f in ("x", "u", "x_a", "alpha", "beta", "held", "sigma", "sigma_bar", "strategy", "y"):
        a, b = getattr(whole, f), getattr(blocks, f)
        assert (a is None and b is None) or (a.dtype == b.dtype and np.array_equal(a, b)), f
