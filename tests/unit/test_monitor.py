"""Unit tests of the online attack monitor (rsw_core.monitor) on simulated attacked trajectories."""

from __future__ import annotations

import itertools
import subprocess
import sys
from dataclasses import fields

import numpy as np

from rsw_core import control, monitor, plant
from rsw_core.linalg import sqnorm

# A 2-mode, 2-state plant, stable under arbitrary switching, with invertible A_s.
A = np.array([[[0.9, 0.2], [0.0, 0.8]], [[0.7, 0.0], [0.3, 0.9]]])
B = np.array([[[0.0], [1.0]], [[1.0], [0.0]]])
K = np.array([[[0.0, -0.3]], [[-0.3, 0.0]]])
GAMMA = 1.0


def simulate(seed: int, runs: int, steps: int, alpha: float, beta: float) -> dict[str, np.ndarray]:
    """Closed loop u = K_sbar xbar + known dither; independent Bernoulli DoS and deception in the GAMMA-ball."""
    g = np.random.default_rng(seed)
    mode = g.integers(1, 3, (runs, steps))
    lost = g.random((runs, steps)) < beta
    deceived = g.random((runs, steps)) < alpha
    v = g.standard_normal((runs, steps, 2))
    x_a = GAMMA * v / np.sqrt(sqnorm(v))[..., None] * np.sqrt(g.random((runs, steps)))[..., None]
    dither = 0.1 * g.standard_normal((runs, steps, 1))
    x = g.standard_normal((runs, 2))
    xbar, sbar = np.zeros((runs, 2)), np.ones(runs, np.int64)
    y, u = np.empty((runs, steps, 2)), np.empty((runs, steps, 1))
    for k in range(steps):
        y[:, k] = np.where(deceived[:, k, None], x_a[:, k], x)
        xbar, sbar = control.hold(~lost[:, k], y[:, k], mode[:, k], xbar, sbar)
        u[:, k] = control.feedback(K, sbar, xbar) + dither[:, k]
        x = plant.step(A, B, mode[:, k], x, u[:, k])
    # What the controller sees: nothing where the packet was lost.
    return dict(delivered=~lost, y=np.where(lost[..., None], np.nan, y), mode=np.where(lost, 0, mode), u=u,
                deceived=deceived)


def spec(alpha: float = 0.1, beta: float = 0.1, **kw: object) -> monitor.MonitorSpec:
    return monitor.MonitorSpec(design_alpha=alpha, design_beta=beta, bound=GAMMA, **kw)  # type: ignore[arg-type]


def run(sp: monitor.MonitorSpec, d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return monitor.run(sp, A, B, d["delivered"], d["y"], d["mode"], d["u"])


def test_monitor_imports_no_rclpy() -> None:
    code = "import sys, rsw_core.monitor; assert not any(m.startswith('rclpy') for m in sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_wilson_hand_values_nan_and_contains_phat() -> None:
    low, high = monitor.wilson(np.array([5, 0, 10]), np.array([10, 10, 10]), 1.96)
    # 5/10: centre 0.5, half 1.96 sqrt(0.025 + 0.009604) / 1.38416 = 0.2634104; 0/10: high = 0.38416 / 1.38416.
    np.testing.assert_allclose(low, [0.2365896, 0.0, 0.7224598], atol=1e-7)
    np.testing.assert_allclose(high, [0.7634104, 0.2775402, 1.0], atol=1e-7)
    lo, hi = monitor.wilson(np.array(81), np.array(263), 1.96)
    # Roots of (n + z^2) p^2 - (2 s + z^2) p + s^2 / n = 0.
    roots = np.sort(np.roots([263 + 1.96**2, -(2 * 81 + 1.96**2), 81**2 / 263]))
    np.testing.assert_allclose([lo, hi], roots, rtol=1e-12)
    lo, hi = monitor.wilson(np.array([0, 3]), np.array([0, 0]), 1.96)
    assert np.isnan(lo).all() and np.isnan(hi).all()
    n = np.arange(1, 200)[:, None]
    s = np.arange(200)[None, :].clip(max=n)
    lo, hi = monitor.wilson(s, n, 1.96)
    assert (lo <= s / n).all() and (s / n <= hi).all() and (lo >= 0).all() and (hi <= 1).all()


def test_no_attacks_all_consistent_no_alarm() -> None:
    out = run(spec(), simulate(1, 20, 500, alpha=0.0, beta=0.0))
    # Slot 0 is the anchor, slot 1 verifies it; every slot from then on is a test and passes.
    assert (out["verdict"][:, :2] == monitor.VERDICT_UNTESTED).all()
    assert (out["verdict"][:, 2:] == monitor.VERDICT_CONSISTENT).all()
    assert (out["flagged"] == 0).all() and (out["alarm"] == 0).all() and (out["lost"] == 0).all()
    assert (out["tested"][:, -1] == 498).all() and (out["deception_rate"][:, -1] == 0).all()
    assert np.nanmax(out["residual"]) <= 1e-12


def test_flags_exactly_the_deceived_tested_steps() -> None:
    d = simulate(2, 1, 20_000, alpha=0.2, beta=0.15)
    out = run(spec(), d)
    v, deceived = out["verdict"][0], d["deceived"][0]
    flagged = v == monitor.VERDICT_FLAGGED
    tested = flagged | (v == monitor.VERDICT_CONSISTENT)
    assert (deceived[flagged] & d["delivered"][0][flagged]).all()
    np.testing.assert_array_equal(flagged[tested], deceived[tested])
    assert out["flagged"][0, -1] == (deceived & tested).sum() == flagged.sum()
    assert out["tested"][0, -1] == tested.sum() > 10_000
    assert (v[~d["delivered"][0]] == monitor.VERDICT_LOST).all()


def test_estimates_converge_and_intervals_cover() -> None:
    alpha, beta = 0.2, 0.15
    out = run(spec(), simulate(3, 1, 20_000, alpha, beta))
    dos, dec = out["dos_rate"][0, -1], out["deception_rate"][0, -1]
    print(f"N=20000: dos {dos:.4f} (true {beta}), deception {dec:.4f} (true {alpha})")
    assert abs(dos - beta) < 0.01 and abs(dec - alpha) < 0.01
    assert out["dos_low"][0, -1] <= beta <= out["dos_high"][0, -1]
    assert out["deception_low"][0, -1] <= alpha <= out["deception_high"][0, -1]

    many = run(spec(), simulate(4, 200, 2_000, alpha, beta))
    dos_cov = np.mean((many["dos_low"][:, -1] <= beta) & (beta <= many["dos_high"][:, -1]))
    dec_cov = np.mean((many["deception_low"][:, -1] <= alpha) & (alpha <= many["deception_high"][:, -1]))
    print(f"200 runs x 2000 steps: coverage dos {dos_cov:.3f}, deception {dec_cov:.3f}")
    assert 0.90 <= dos_cov <= 0.99 and 0.90 <= dec_cov <= 0.99


def test_window_estimates_are_exact_over_the_last_window() -> None:
    sp = spec(window=50)
    d = simulate(5, 10, 400, alpha=0.3, beta=0.2)
    out = run(sp, d)
    v = out["verdict"]
    tested = (v == monitor.VERDICT_CONSISTENT) | (v == monitor.VERDICT_FLAGGED)

    def last(a: np.ndarray) -> np.ndarray:
        c = np.cumsum(a, axis=1)
        return c - np.pad(c, ((0, 0), (sp.window, 0)))[:, : c.shape[1]]

    n_w, lost_w = np.minimum(np.arange(1, 401), sp.window), last(v == monitor.VERDICT_LOST)
    t_w, f_w = last(tested), last(v == monitor.VERDICT_FLAGGED)
    np.testing.assert_array_equal(out["dos_window_rate"], lost_w / n_w)
    np.testing.assert_array_equal(out["deception_window_rate"], np.where(t_w > 0, f_w / np.maximum(t_w, 1), np.nan))
    # alarm_details recovers the window counts exactly and reports the alarm_z interval of the test that fired.
    status = monitor.MonitorStatus(**out)
    for kind, s, n, s_w, nn, design in ((monitor.ALARM_DOS, out["lost"], out["slots"], lost_w, n_w, sp.design_beta),
                                        (monitor.ALARM_DECEPTION, out["flagged"], out["tested"], f_w, t_w,
                                         sp.design_alpha)):
        est, low, high, des = monitor.alarm_details(sp, status, kind)
        cum = (n >= sp.min_samples) & (monitor.wilson(s, n, sp.alarm_z)[0] > design)
        lo, hi = monitor.wilson(np.where(cum, s, s_w), np.where(cum, n, nn), sp.alarm_z)
        assert des == design and cum.any() and (~cum).any()
        np.testing.assert_array_equal(low, lo)
        np.testing.assert_array_equal(high, hi)
        assert np.array_equal(est, np.where(cum, s / np.maximum(n, 1), np.where(nn > 0, s_w / np.maximum(nn, 1),
                                                                                np.nan)), equal_nan=True)


def test_dos_alarm_raised_above_design_and_rare_at_design() -> None:
    sp = spec(beta=0.1)
    out = run(sp, simulate(6, 20, 2_000, alpha=0.0, beta=0.3))
    raises = []
    for r in range(20):
        alarms = [0, *out["alarm"][r].tolist()]
        edges = [(k, e) for k, (a, b) in enumerate(itertools.pairwise(alarms)) for e in monitor.alarm_edges(a, b)]
        up = [k for k, e in edges if e == (monitor.ALARM_DOS, True)]
        down = [k for k, e in edges if e == (monitor.ALARM_DOS, False)]
        # Hysteresis: raised once on strong evidence, kept while the estimates stay above the design rate.
        assert len(up) == 1 and not down and up[0] < 200, (r, edges)
        assert all(e[0] == monitor.ALARM_DOS for _, e in edges)
        raises.append(len(up))
    print(f"DoS alarm (true 0.3, design 0.1), 20 runs: raised {raises} times, first at step "
          f"{[int(np.argmax(a & monitor.ALARM_DOS)) for a in out['alarm']]}")
    first = int(np.argmax(out["alarm"][0] & monitor.ALARM_DOS))
    est, low, _, design = monitor.MonitorStatus(**{k: v[0, first] for k, v in out.items()}).alarm_evidence(
        sp, monitor.ALARM_DOS)
    assert low > design == 0.1 and est > 0.1

    many = run(spec(alpha=0.1, beta=0.1), simulate(7, 200, 2_000, alpha=0.1, beta=0.1))
    false_dos = np.mean((many["alarm"] & monitor.ALARM_DOS).any(axis=1))
    false_dec = np.mean((many["alarm"] & monitor.ALARM_DECEPTION).any(axis=1))
    print(f"at the design rates, 200 runs x 2000 steps: runs with a DoS alarm {false_dos:.3f}, "
          f"with a deception alarm {false_dec:.3f}")
    assert false_dos < 0.05 and false_dec < 0.05


def test_value_beyond_bound_sets_bound_alarm() -> None:
    sp = spec(alpha=0.5, beta=0.5)
    d = simulate(8, 1, 100, alpha=0.0, beta=0.0)
    d["y"][0, 20] = [0.0, 0.5 * GAMMA]  # false but inside the bound
    d["y"][0, 40] = [3.0 * GAMMA, 0.0]  # false and outside it
    out = run(sp, d)
    v = out["verdict"][0]
    assert v[20] == v[40] == monitor.VERDICT_FLAGGED and out["flagged"][0, -1] == 2
    bound = out["alarm"][0] & monitor.ALARM_BOUND
    assert not bound[:40].any() and bound[40:].all() and out["beyond_bound"][0, -1] == 1
    assert monitor.alarm_edges(int(out["alarm"][0, 39]), int(out["alarm"][0, 40])) == [(monitor.ALARM_BOUND, True)]
    est, low, high, design = monitor.alarm_details(sp, monitor.MonitorStatus(**out), monitor.ALARM_BOUND)
    assert est[0, -1] == 1.0 and np.isnan(low).all() and np.isnan(high).all() and design == GAMMA


def test_alarm_edges_order() -> None:
    assert monitor.alarm_edges(0, 7) == [(1, True), (2, True), (4, True)]
    assert monitor.alarm_edges(5, 6) == [(1, False), (2, True)]
    assert monitor.alarm_edges(3, 3) == []


def test_batch_of_fifty_equals_fifty_single_runs() -> None:
    sp = spec(window=20, min_samples=10, alpha=0.05, beta=0.05)
    d = simulate(9, 50, 300, alpha=0.25, beta=0.25)
    out = run(sp, d)
    for r in range(50):
        st = monitor.initial(sp, 2, ())
        rows: list[monitor.MonitorStatus] = []
        for k in range(300):
            st, status = monitor.step(sp, st, A, B, d["delivered"][r, k], d["y"][r, k], d["mode"][r, k], d["u"][r, k])
            rows.append(status)
        for f in fields(monitor.MonitorStatus):
            single = np.array([getattr(s, f.name) for s in rows])
            assert single.dtype == out[f.name].dtype, f.name
            assert np.array_equal(single, out[f.name][r], equal_nan=True), (r, f.name)
        # One run's status holds Python scalars (the node publishes them as they are); its alarm
        # evidence is the batch's too.
        assert all(type(getattr(rows[-1], f.name)) in (int, float) for f in fields(monitor.MonitorStatus))
        batch = monitor.MonitorStatus(**out)
        for kind in monitor.ALARM_KINDS:
            whole = monitor.alarm_details(sp, batch, kind)
            for k in (0, 150, 299):
                one = monitor.alarm_details(sp, rows[k], kind)
                assert all(np.array_equal(a, b[r, k] if np.ndim(b) else b, equal_nan=True)
                           for a, b in zip(one, whole, strict=True)), (r, k, kind)
    assert (out["alarm"] & monitor.ALARM_DOS).any() and (out["alarm"] & monitor.ALARM_DECEPTION).any()
