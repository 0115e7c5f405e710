"""State-dependent and mixed switching (Section 3.2, Theorem 3) in the core and the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from rsw_core import scenario, supervisor
from rsw_core.linalg import quad
from rsw_core.simulate import simulate

HORIZON = 300


def test_builtin_mixed_scenarios_load_and_warn() -> None:
    e2 = scenario.load("example2")
    assert e2.switching.law == "mixed" and e2.supervisor is not None and e2.supervisor.mu == 1.05
    assert not e2.warnings
    e3 = scenario.load("example3-mixed")
    assert e3.supervisor is not None and e3.supervisor.mu == 2.0 and e3.warnings
    assert "infeasible" in e3.warnings[0]
    assert scenario.load("example3-mixed-feasible").supervisor.mu == 1.05  # type: ignore[union-attr]


def test_state_law_needs_a_supervisor() -> None:
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.load("example1").with_overrides(law="state")
    assert err.value.field == "supervisor"
    data = scenario.load("example2").to_dict()
    data["supervisor"]["Q"][0] = [[1.0, 0.0], [0.0, -1.0]]
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.from_dict(data)
    assert err.value.field == "supervisor.Q[0]"


@pytest.mark.parametrize("law", ["state", "mixed"])
def test_strategy2_never_applies_a_nonzero_u(law: str) -> None:
    tr = simulate(scenario.load("example2").with_overrides(law=law, steps=HORIZON), runs=100)
    s2 = tr.strategy[:, :-1] == 2
    assert s2.any()
    assert np.all(tr.u[s2] == 0.0)
    assert np.all(tr.u[tr.beta] == 0.0), "under DoS the switched controller applies xhat = 0"


@pytest.mark.parametrize("tau_d2", [0, 3, 7])
def test_state_dependent_switches_follow_phi_and_respect_tau_d2(tau_d2: int) -> None:
    data = scenario.load("example2").to_dict()
    data["supervisor"]["tau_d2"] = tau_d2
    sc = scenario.from_dict(data).with_overrides(law="state", steps=200)
    tr = simulate(sc, runs=30)
    sp = sc.supervisor_spec()
    assert sp is not None
    for r in range(30):
        sig, x = tr.sigma[r], tr.x[r]
        ks = np.flatnonzero(np.diff(sig)) + 1
        if len(ks) > 1:
            assert np.all(np.diff(ks) >= max(tau_d2, 1))
        for k in ks:
            p, q = sig[k - 1], sig[k]
            v = [float(quad(x[k], sp.Q[i])) for i in range(2)]
            assert v[p - 1] > sp.mu * v[q - 1], "switched although phi(k) <= 0"
        for k in range(1, 200):
            refs = [0, *ks[ks < k]]  # the dwell counts from k = 0 before the first switch
            if sig[k] == sig[k - 1] and all(k - j >= tau_d2 for j in refs) and k not in ks:
                p = sig[k]
                v = [float(quad(x[k], sp.Q[i])) for i in range(2)]
                assert v[p - 1] <= sp.mu * v[2 - p], f"phi(k) > 0 at k={k} without a switch"


def test_strategy_changes_follow_threshold_and_dwell() -> None:
    sc = scenario.load("example2").with_overrides(steps=HORIZON)
    sp = sc.supervisor_spec()
    assert sp is not None and sp.threshold == sc.attack.bound
    tr = simulate(sc, runs=50)
    norms = np.linalg.norm(tr.x, axis=2)
    for r in range(50):
        s, sig = tr.strategy[r], tr.sigma[r]
        for k in np.flatnonzero(np.diff(s)) + 1:
            if s[k] == 2:
                # the last switch before k (a Strategy 2 switch may follow at k itself)
                last = max([j for j in range(1, k) if sig[j] != sig[j - 1]] or [0])
                assert norms[r, k] <= sp.threshold and k - last >= sp.tau_d1
            else:
                assert norms[r, k] > sp.threshold


def test_mixed_law_converges_under_deception_where_time_law_does_not() -> None:
    """Example 2, deception and DoS at 0.13: mixed reaches E||x||^2 < 1e-8 within 300 steps.

    300 steps: the mixed law is measured below 1e-20 by k = 100 here, so 300 leaves a wide
    margin; the time-dependent law's E||x||^2 settles around 1e-3 (the bound psi's regime) and
    its minimum over the last 100 steps stays above 1e-5.
    """
    sc = scenario.load("example2").with_overrides(steps=HORIZON)
    mixed = simulate(sc, runs=100)
    time_law = simulate(sc.with_overrides(law="time"), runs=100)
    assert mixed.alpha.mean() > 0.1, "deception must be active"
    assert mixed.ms_x[-1] < 1e-8
    assert time_law.ms_x[-100:].min() > 1e-5


def test_supervisor_batch_equals_single() -> None:
    sc = scenario.load("example2")
    sp = sc.supervisor_spec()
    assert sp is not None
    xs = np.random.default_rng(0).standard_normal((50, 2)) * 0.2
    batch = supervisor.initial(sp, 1, (50,))
    singles = [supervisor.initial(sp, 1, ()) for _ in range(50)]
    for k in range(1, 30):
        batch = supervisor.step(sp, batch, xs * 0.9**k, k)
        for i in range(50):
            singles[i] = supervisor.step(sp, singles[i], xs[i] * 0.9**k, k)
            assert singles[i].mode == batch.mode[i] and singles[i].strategy == batch.strategy[i]
