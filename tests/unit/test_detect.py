"""Noise in the loop, the residual detectors and the stealthy attacker (issue 19), without ROS."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from rsw_core import detect, detection, moments, noise
from rsw_core import scenario as scn
from rsw_core.linalg import sqnorm
from rsw_core.simulate import Trajectories, simulate

# sha256 of simulate(name, runs=4, steps=120)'s x, u, x_a, sigma, alpha, beta, taken on the code before
# noise existed (main at issue 19's start): a scenario without noise must stay bit for bit what it was.
BEFORE_NOISE = {
    "example1": "2d16b36820a804c00d0e3347b0d923edbdec0e208443f10dc0a4d55c03c1da5f",
    "example3": "59f1fcbde6d7079dd550496a5757b18915689043e675a6fc29b3c27d7e47614a",
    "example2": "f93029f278d8373a1534dfb7f25ee5c2729fe00efdf837123ec28bc51a2df0eb",
    "example3-mixed-feasible": "bbe070c47bcaf97a796a62a04e3ad66be04e3b0f35d3b6c6b9aa68b2831e0964",
}
# E||x(k)||^2 of example3, k = 0..50, taken on the same code (its sha256 was 46527856...ebae8 with
# OpenBLAS's Haswell and Zen kernels). Its products go through BLAS, whose kernels differ between CPUs
# in the last bits (measured with OPENBLAS_CORETYPE: SkylakeX is 3.7e-16 relative away, Sandybridge
# 2.9e-15), so the check is 1e-13 relative, not a digest; the simulator's digests above hold on all.
MOMENTS_BEFORE_NOISE = np.array([
    2.0, 0.5572133533837772, 0.41614436867391513, 0.4606124076014344, 0.44809550539809156,
    0.37772929793555393, 0.2872444508908842, 0.2029754207332147, 0.13585735091318796, 0.08722587451015734,
    0.05418261828943247, 0.039646286210693105, 0.028252158350873524, 0.019738255751643223,
    0.013528573800049045, 0.009093881666290134, 0.005993516697621879, 0.0038739013943875217,
    0.002459042077098932, 0.001538871850890955, 0.0009573694462748748, 0.00027614262637624303,
    0.0001228837959659284, 9.828489831689012e-05, 9.040043323781254e-05, 7.762741639424112e-05,
    6.127758290634101e-05, 4.537856275243608e-05, 3.2234303527736436e-05, 2.2428835590315045e-05,
    1.5611994383849574e-05, 1.7970191208035844e-05, 2.204771081738036e-05, 2.610189968862106e-05,
    2.9676254686848263e-05, 3.268642930954086e-05, 3.515018346916671e-05, 3.7119708648154766e-05,
    3.866048087712612e-05, 3.9841273235230896e-05, 4.0728230220977726e-05, 3.530949586208588e-05,
    2.7735517887916147e-05, 2.0696836515899643e-05, 1.514191320473155e-05, 1.1143032164201405e-05,
    8.436636771549914e-06, 6.686243394183991e-06, 5.593314929734993e-06, 4.929972014473071e-06,
    4.536707462650049e-06
])


def _digest(t: Trajectories) -> str:
    h = hashlib.sha256()
    for a in (t.x, t.u, t.x_a, t.sigma, t.alpha, t.beta):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", sorted(BEFORE_NOISE))
def test_noise_free_scenarios_unchanged_bit_for_bit(name: str) -> None:
    t = simulate(scn.load(name), runs=4, steps=120)
    assert t.y is None
    assert _digest(t) == BEFORE_NOISE[name]


def test_noise_free_moments_unchanged_to_the_last_bits() -> None:
    cv = moments.curves(scn.load("example3"), steps=50)
    np.testing.assert_allclose(cv.ms_x, MOMENTS_BEFORE_NOISE, rtol=1e-13, atol=0)


def test_noise_has_its_own_stream_and_round_trips() -> None:
    noisy = scn.load("example3-noisy")
    again = scn.from_text(noisy.to_yaml())
    assert again.to_dict() == noisy.to_dict() and again.noise == noisy.noise
    quiet = scn.from_dict({**noisy.to_dict(), "noise": {}})
    assert not quiet.noise.active and "noise" not in quiet.to_dict()
    a, b = simulate(noisy, runs=3, steps=60), simulate(quiet, runs=3, steps=60)
    # The attack draws are untouched by the noise stream; the states differ.
    assert np.array_equal(a.alpha, b.alpha) and np.array_equal(a.beta, b.beta)
    assert a.y is not None and not np.array_equal(a.x, b.x)
    # The sensor adds v(k) to the true state; the controller gets y or x_a.
    assert np.array_equal(a.received, np.where(a.alpha[..., None], a.x_a, a.y))
    # Run r is the same run alone or in a batch.
    one = simulate(noisy, runs=1, steps=60, first_run=2)
    assert np.array_equal(one.x[0], a.x[2]) and one.y is not None and np.array_equal(one.y[0], a.y[2])


def test_noise_factor_and_draws() -> None:
    cov = np.array([[[2.0, 0.5], [0.5, 1.0]], [[1.0, 1.0], [1.0, 1.0]]])  # the second is singular
    L = noise.factor(cov)
    assert np.allclose(L @ np.transpose(L, (0, 2, 1)), cov)
    z = noise.draw(7, 3, 2000, 2).w
    w = z @ L[0].T
    assert np.allclose(np.cov(w.T), cov[0], atol=0.15)


@pytest.mark.parametrize(("block", "field", "text"), [
    ({"process": [[[1.0, 0.2], [0.0, 1.0]]] * 2}, "noise.process[0]", "symmetric"),
    ({"measurement": [[[1.0, 0.0], [0.0, -1e-3]]] * 2}, "noise.measurement[0]", "positive semidefinite"),
    ({"process": [[[1.0, 0.0], [0.0, 1.0]]]}, "noise.process", "one n_x x n_x covariance per mode"),
    ({"process": [[[1.0]], [[1.0]]]}, "noise.process[0]", "must have 2 rows"),
    ({"sensor": []}, "noise.sensor", "unknown key"),
])
def test_bad_noise_names_the_field(block: dict[str, object], field: str, text: str) -> None:
    data = scn.load("example3").to_dict()
    data["noise"] = block
    with pytest.raises(scn.ScenarioError) as exc:
        scn.from_dict(data)
    assert exc.value.field == field and text in str(exc.value)


def test_moments_with_noise_equal_a_large_monte_carlo() -> None:
    sc = scn.load("example3-noisy")  # Bernoulli deception and DoS at 0.13, ball generator, noise in both modes
    steps, runs = 40, 6000
    t = simulate(sc, runs=runs, steps=steps)
    sq = sqnorm(t.x)
    mean, se = sq.mean(axis=0), sq.std(axis=0, ddof=1) / math.sqrt(runs)
    exact = moments.curves(sc, steps=steps).ms_x
    z = np.abs(mean - exact)[1:] / se[1:]
    assert z.max() < 4.5, z.max()
    # One statistic with an honest error (the steps of a run are correlated, runs are not): the mean of
    # ||x(k)||^2 over k = 20..40 per run.
    # (4 standard errors: this seed's attack draws alone put the noise-free time average 2 above its exact value.)
    per_run = sq[:, 20:].mean(axis=1)
    se_avg = per_run.std(ddof=1) / math.sqrt(runs)
    assert abs(per_run.mean() - exact[20:].mean()) < 4.0 * se_avg
    # The noise terms themselves, sharply: the same runs without noise share every attack draw, so the
    # per-run difference isolates what the noise adds, against the exact curves' difference.
    quiet = scn.from_dict({**sc.to_dict(), "noise": {}})
    exact_quiet = moments.curves(quiet, steps=steps).ms_x
    assert exact[-1] > 1.5 * exact_quiet[-1]  # the noise floor is a large part of E||x||^2 late on
    diff = per_run - sqnorm(simulate(quiet, runs=runs, steps=steps).x)[:, 20:].mean(axis=1)
    se_diff = diff.std(ddof=1) / math.sqrt(runs)
    assert abs(diff.mean() - (exact[20:] - exact_quiet[20:]).mean()) < 3.0 * se_diff


def test_residual_is_chi_square_on_genuine_packets() -> None:
    base = detection.attack_free(scn.load("example3-noisy"))
    t = simulate(base, runs=200, steps=100)
    model = detect.ResidualModel.of(base)
    z, tested = detect.residuals(model, ~t.beta, t.received, t.sigma[:, :-1], t.u)
    zz = z[tested]
    assert tested[:, 0].sum() == 0 and tested[:, 1:].all()
    assert abs(zz.mean() - 2.0) < 0.06  # E chi2_2 = 2; 19,800 tests, sd of the mean about 0.015 (x correlation)
    assert abs((zz > detect.chi2_threshold(0.05, 2)).mean() - 0.05) < 0.006


def test_detectors_need_noise() -> None:
    with pytest.raises(scn.ScenarioError) as exc:
        detect.ResidualModel.of(scn.load("example3"))
    assert exc.value.field == "noise"


@pytest.mark.parametrize(("name", "kw"), [("chi2", {"fa_rate": 0.01}), ("window_chi2", {"fa_rate": 0.01}),
                                          ("cusum", {"arl0": 100.0})])
def test_measured_false_alarms_match_the_target(name: str, kw: dict[str, float]) -> None:
    res = detection.study(scn.load("example3-noisy"), name, attacks=(), runs=150, steps=200, roc=False, **kw)
    lo, hi = res["false_alarm_interval_95_with_calibration"]
    mlo, mhi = res["false_alarm_interval_95"]
    target = res["target_false_alarm_rate"]
    assert res["false_alarms"] > 100 and res["false_alarm_runs"] == res["calibration"]["runs"] >= 150
    # The measured rate's interval, widened by the calibration runs' own Monte Carlo error (none for
    # chi2, whose quantile is exact), holds the target.
    assert lo <= mlo <= mhi <= hi and (name != "chi2" or (lo, hi) == (mlo, mhi))
    assert lo <= target <= hi, (lo, res["false_alarm_rate"], hi)
    if name == "cusum":
        assert res["target_arl0"] == 100.0 and abs(res["arl0"] / 100.0 - 1.0) < 0.2


def test_delay_against_a_hand_computed_case() -> None:
    """A constant false state c in every packet: the residual is (I - A_p - B_p K_p) c, known in closed form."""
    data = scn.load("example3-noisy").to_dict()
    c = [0.08, -0.06]
    data["attack"].update(alpha_bar=1.0, beta_bar=0.0, generator="constant", constant=c)
    data["switching"]["dwell"] = 1000  # one mode throughout: one residual covariance
    sc = scn.from_dict(data)
    t = simulate(sc, runs=3, steps=60)
    model = detect.ResidualModel.of(sc)
    z, tested = detect.residuals(model, ~t.beta, t.received, t.sigma[:, :-1], t.u)
    A, B, K = sc.A[0], sc.B[0], sc.K[0]
    r = (np.eye(2) - A - B @ K) @ np.array(c)
    z_hand = float(r @ np.linalg.solve(model.cov[0, 0], r))
    assert np.allclose(z[:, 1:], z_hand, rtol=1e-12)
    onsets = np.zeros(3, dtype=np.int64)  # alpha(0) = 1: the attack starts at k = 0; k = 1 is the first test
    bias = detect.cusum_bias(2)
    h = 3.5 * (z_hand - bias)  # the CUSUM grows by z - b per step: crosses h at k = 4
    cases = [(detect.Chi2(z_hand * 0.99), 1), (detect.Chi2(z_hand * 1.01), None),
             (detect.WindowChi2(5 * z_hand * 0.99, 5), 5), (detect.Cusum(h, bias), 4)]
    for det, delay in cases:
        hit, first = detection._after(detect.run(det, z, tested).alarm, onsets)
        if delay is None:
            assert not hit.any()
        else:
            assert hit.all() and (first - onsets == delay).all(), (det, first)


@pytest.mark.parametrize("name", detect.DETECTORS)
def test_stealthy_residual_never_crosses_its_threshold(name: str) -> None:
    # chi2's budget is the threshold, CUSUM's at least its bias (S <= h after every step); the window's is the
    # threshold minus genuine terms still in it at the start, which at a high rate may already be spent.
    fa = 0.01 if name == "window_chi2" else 0.05
    res = detection.study(scn.load("example3-noisy"), name, fa_rate=fa, attacks=("stealthy", "bernoulli"),
                          runs=40, steps=160, roc=False)
    st = res["attacks"]["stealthy"]
    assert st["detection_probability"] == 0.0 and st["alarm_rate_after_onset"] == 0.0
    assert st["max_statistic_after_onset"] <= res["threshold"]
    assert st["max_statistic_over_threshold"] > 0.9  # it spends its budget
    assert st["damage_ratio"] > 10.0  # and it pushes the state far above the noise floor
    assert res["attacks"]["bernoulli"]["detection_probability"] == 1.0


def test_stealthy_needs_the_time_law_and_no_dos() -> None:
    data = scn.load("example3-noisy").to_dict()
    data["attack"]["deception"] = {"model": "stealthy", "detector": "chi2", "threshold": 9.2, "start": 10}
    with pytest.raises(scn.ScenarioError) as exc:
        simulate(scn.from_dict(data), runs=1, steps=20)
    assert exc.value.field == "attack.beta_bar"
    data["attack"]["deception"]["detector"] = "kalman"
    with pytest.raises(scn.ScenarioError) as exc:
        scn.from_dict(data)
    assert exc.value.field == "attack.deception.detector"


@pytest.mark.parametrize(("args", "text"), [
    (["--detector", "cusum", "--fa-rate", "0.01", "--arl0", "100"], "--fa-rate/--arl0"),
    (["--detector", "chi2", "--fa-rate", "1.5"], "--fa-rate: must be in (0, 0.5)"),
    (["--detector", "chi2", "--arl0", "1"], "--arl0: must be in (2, 1e6)"),
    (["--detector", "chi2", "--runs", "1"], "--runs: must be >= 2"),
    (["--detector", "chi2", "--onset", "5000"], "--onset"),
    (["--detector", "window_chi2", "--window", "0"], "--window: must be >= 1"),
])
def test_detect_flags_exit_2_naming_the_flag(args: list[str], text: str, capsys: pytest.CaptureFixture[str]) -> None:
    from rsw_cli import cli

    assert cli.main(["detect", "example3-noisy", *args]) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err, err
