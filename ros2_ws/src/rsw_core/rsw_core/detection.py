"""`rsw detect`: detection delay against false alarms, at matched false-alarm rates, in the simulator.

For one detector (rsw_core.detect) the study (1) calibrates its threshold on attack-free runs of the
scenario drawn from their own seed (rng.Stream.CALIBRATION), (2) measures its false-alarm rate on
as many fresh attack-free runs (the scenario's seed; at least `runs`), and (3) runs each attack
with the same seed, hence the same noise draws as the first `runs` of them, and reports the
fraction of runs with an alarm at or after the attack's onset, the mean and worst delay from
onset to the first such alarm, the chance of such an alarm without the attack (the same onsets
on the attack-free runs), and E||x||^2 after onset against that noise floor.
A threshold sweep gives the ROC (false-alarm rate, detection probability per attack); the stealthy
attacker stays designed for the nominal threshold throughout the sweep.

Attacks (keys of the result): `bernoulli` (the paper's bounded deception at attack.alpha_bar from
k = 0, the scenario's generator), `stealthy` (rsw_core.attack_models.stealthy from `onset`),
`replay` (the sensor's values of steps onset/2 .. onset-1, recorded at rest, replayed from `onset`),
`bernoulli_dos` and `gilbert_elliott` (bursty DoS, mean burst 5) at attack.beta_bar from k = 0. The
onset of the Bernoulli and DoS attacks is each run's first attacked step.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NotRequired, TypedDict

import numpy as np

from rsw_core import detect
from rsw_core.linalg import sqnorm
from rsw_core.rng import Stream
from rsw_core.scenario import Scenario, ScenarioError, from_dict
from rsw_core.simulate import Trajectories, simulate

ATTACKS = ("bernoulli", "stealthy", "replay", "bernoulli_dos", "gilbert_elliott")
DEFAULT_ATTACKS = ("bernoulli", "stealthy", "replay", "gilbert_elliott")
DEFAULT_FA_RATE = 0.001
DEFAULT_BURST = 5.0
FALLBACK_RATE = 0.13  # attack rate when the scenario's own is 0 (Example 3's alpha_bar, beta_bar)
ROC_SCALES = (0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0)
# Calibration runs hold about this many false alarms at the target rate: the windowed test's and CUSUM's
# alarms come in clusters, so far fewer are independent (at 0.002 per step, 667 runs put the windowed
# threshold 0.15 % high, i.e. its rate 15 % low; 3,000 runs agree within 0.3 %).
CALIBRATION_ALARMS = 3000
MAX_CALIBRATION_RUNS = 6000


class AttackFigures(TypedDict):
    """One attack's figures in `study`'s result (``attacks[name]``); None where no run was attacked or alarmed."""

    runs: int
    attacked_runs: int
    detection_probability: float | None  # fraction of attacked runs with an alarm at or after onset
    chance_detection_probability: float | None  # the same onsets on the attack-free runs
    mean_delay_steps: float | None
    median_delay_steps: float | None
    worst_delay_steps: int | None
    mean_onset_step: float | None
    alarm_rate_after_onset: float | None  # alarms per defined step after onset
    max_statistic_after_onset: float | None
    ms_x_after_onset: float  # E||x||^2 after onset (NaN when no step is after it)
    noise_floor_ms_x: float  # the same on the attack-free runs
    damage_ratio: NotRequired[float | None]  # ms_x_after_onset / noise_floor_ms_x; always set by study
    max_statistic_over_threshold: NotRequired[float | None]  # stealthy only


class RocRow(TypedDict):
    """One point of `study`'s ROC (``roc``): the threshold, its false-alarm rate, P_D per attack."""

    threshold: float
    false_alarm_rate: float
    detection_probability: dict[str, float | None]


Raw = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""An attack's z (R, N), tested (R, N), onsets (R,) and attacked runs (R,), kept for the ROC."""


def attack_free(sc: Scenario) -> Scenario:
    """The scenario without attacks (noise stays): what false alarms are measured on."""
    d = sc.to_dict()
    att = d["attack"]
    att["alpha_bar"], att["beta_bar"], att["dependent"] = 0.0, 0.0, False
    att.pop("dos", None)
    att.pop("deception", None)
    if att.get("generator") in ("adaptive", "constant"):
        att["generator"] = "ball"
        att.pop("constant", None)
    return from_dict(d)


def attacked(base: Scenario, sc: Scenario, name: str, det: detect.Detector, onset: int) -> Scenario:
    """The attack-free scenario with attack `name` (see the module docstring)."""
    d = base.to_dict()
    att = d["attack"]
    alpha = sc.attack.alpha_bar or FALLBACK_RATE
    beta = sc.attack.beta_bar or FALLBACK_RATE
    if name == "bernoulli":
        att["alpha_bar"] = alpha
        att["generator"] = sc.attack.generator if sc.attack.generator != "adaptive" else "ball"
        if sc.attack.constant is not None:
            att["constant"] = list(sc.attack.constant)
    elif name == "stealthy":
        block: dict[str, Any] = {"model": "stealthy", "detector": det.name, "threshold": det.threshold,
                                 "start": onset}
        if isinstance(det, detect.WindowChi2):
            block["window"] = det.window
        if isinstance(det, detect.Cusum):
            block["bias"] = det.bias
        att["deception"] = block
    elif name == "replay":
        att["deception"] = {"model": "replay", "record_from": onset // 2, "window": onset - onset // 2,
                            "start": onset}
    elif name == "bernoulli_dos":
        att["beta_bar"] = beta
    elif name == "gilbert_elliott":
        att["beta_bar"] = beta
        att["dos"] = {"model": "gilbert_elliott", "burst": DEFAULT_BURST}
    else:
        raise ScenarioError("--attack", f"unknown attack {name!r}; known: {', '.join(ATTACKS)}")
    return from_dict(d)


def calibration_seed(seed: int) -> int:
    """The calibration runs' seed: its own stream of the scenario's seed, never the evaluation runs'."""
    state = np.random.SeedSequence([seed, int(Stream.CALIBRATION)]).generate_state(2, dtype=np.uint64)
    return int(state[0] >> np.uint64(1))


def _traces(model: detect.ResidualModel, t: Trajectories) -> tuple[np.ndarray, np.ndarray]:
    return detect.residuals(model, ~t.beta, t.received, t.sigma[:, :-1], t.u)


def run_interval(tr: detect.Trace, z: float = 1.96) -> tuple[float, float]:
    """A 95 % interval of the per-step false-alarm rate from the runs as independent clusters.

    Alarms of one run are correlated (consecutive residuals share v(k); windows and CUSUM carry memory),
    so a binomial interval over steps would be too narrow; the runs are independent, so the ratio
    estimator's delta-method interval over runs is honest.
    """
    a = tr.alarm.sum(axis=1).astype(float)
    n = tr.defined.sum(axis=1).astype(float)
    R = a.shape[0]
    if R < 2 or n.sum() == 0:
        return math.nan, math.nan
    rate = a.sum() / n.sum()
    resid = a - rate * n
    se = math.sqrt(float((resid**2).sum()) / (R * (R - 1))) / float(n.mean())
    return max(0.0, rate - z * se), rate + z * se


def _onsets(t: Trajectories, name: str, onset: int) -> np.ndarray:
    """Each run's first attacked step (N when the attack never happened)."""
    flags = t.beta if name in ("bernoulli_dos", "gilbert_elliott") else t.alpha
    if name in ("stealthy", "replay"):
        return np.full(flags.shape[0], onset)
    N = flags.shape[1]
    return np.asarray(np.where(flags.any(axis=1), flags.argmax(axis=1), N))


def _after(alarm: np.ndarray, onsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(detected (R,), first alarm step at or after onset (R,), -1 when none)."""
    k = np.arange(alarm.shape[1])[None, :]
    late = alarm & (k >= onsets[:, None])
    hit = np.asarray(late.any(axis=1))
    return hit, np.asarray(np.where(hit, late.argmax(axis=1), -1))


def _ms_after(t: Trajectories, onsets: np.ndarray) -> float:
    sq = sqnorm(t.x[:, 1:])  # x(k+1): the state the step-k packet acted on
    k = np.arange(sq.shape[1])[None, :]
    mask = k >= onsets[:, None]
    return float(sq[mask].mean()) if mask.any() else math.nan


def _attack_figures(name: str, det: detect.Detector, model: detect.ResidualModel, t: Trajectories,
                    null: Trajectories, null_trace: detect.Trace, onset: int) -> tuple[AttackFigures, Raw]:
    z, tested = _traces(model, t)
    tr = detect.run(det, z, tested)
    onsets = _onsets(t, name, onset)
    attacked_runs = onsets < t.alpha.shape[1]
    hit, first = _after(tr.alarm, onsets)
    hit_null, _ = _after(null_trace.alarm, onsets)
    delays = (first - onsets)[hit & attacked_runs]
    n_att = int(attacked_runs.sum())
    k = np.arange(tr.alarm.shape[1])[None, :]
    after = (k >= onsets[:, None]) & tr.defined
    out: AttackFigures = {
        "runs": int(t.x.shape[0]), "attacked_runs": n_att,
        "detection_probability": float((hit & attacked_runs).sum() / n_att) if n_att else None,
        "chance_detection_probability": float((hit_null & attacked_runs).sum() / n_att) if n_att else None,
        "mean_delay_steps": float(delays.mean()) if delays.size else None,
        "median_delay_steps": float(np.median(delays)) if delays.size else None,
        "worst_delay_steps": int(delays.max()) if delays.size else None,
        "mean_onset_step": float(onsets[attacked_runs].mean()) if n_att else None,
        "alarm_rate_after_onset": float(tr.alarm[after].sum() / after.sum()) if after.any() else None,
        "max_statistic_after_onset": float(tr.statistic[after].max()) if after.any() else None,
        "ms_x_after_onset": _ms_after(t, onsets),
        "noise_floor_ms_x": _ms_after(null, onsets),
    }
    floor = out["noise_floor_ms_x"]
    out["damage_ratio"] = out["ms_x_after_onset"] / floor if floor and floor > 0 else None
    return out, (z, tested, onsets, attacked_runs)


def study(sc: Scenario, detector: str, fa_rate: float | None = None, arl0: float | None = None,
          attacks: tuple[str, ...] = DEFAULT_ATTACKS, runs: int = 200, steps: int | None = None,
          window: int = detect.DEFAULT_WINDOW, bias: float | None = None, onset: int | None = None,
          roc: bool = True) -> dict[str, Any]:
    """The detect study's JSON-ready result (see the module docstring)."""
    if fa_rate is None and arl0 is None:
        fa_rate = DEFAULT_FA_RATE
    if sc.switching.law != "time" and "stealthy" in attacks:
        raise ScenarioError("switching.law", "the stealthy attacker needs the time law")
    n_steps = sc.steps if steps is None else steps
    base = attack_free(sc.with_overrides(steps=n_steps))
    model = detect.ResidualModel.of(base)  # raises when the scenario has no (or too little) noise
    start = n_steps // 2 if onset is None else onset
    if not 2 <= start < n_steps:
        raise ScenarioError("--onset", f"must be in [2, {n_steps - 1}] (the run's steps), got {start}")
    target_rate = fa_rate if fa_rate is not None else 1.0 / float(arl0)  # type: ignore[arg-type]
    cal_runs = int(min(MAX_CALIBRATION_RUNS, max(200, math.ceil(CALIBRATION_ALARMS / (target_rate * n_steps)))))
    cal_seed = calibration_seed(sc.seed)
    cal = simulate(base, runs=cal_runs, seed=cal_seed)
    cz, ct = _traces(model, cal)
    b = detect.cusum_bias(sc.n_x) if bias is None else bias
    threshold = detect.calibrate(detector, cz, ct, sc.n_x, fa_rate=fa_rate, arl0=arl0, window=window, bias=b)
    det = detect.make(detector, threshold, sc.n_x, window, b)

    # False alarms are measured on as many fresh attack-free runs as the calibration used (at least
    # `runs`): with 400 runs the windowed test's clustered alarms gave 0.00146 (0.001..0.00191) for a
    # target of 0.002, where 5,000 fresh runs give 0.00202. The first `runs` of them (the same draws
    # as the attacked runs) give each attack's chance and noise floor.
    fa_runs = max(runs, cal_runs)
    null_all = simulate(base, runs=fa_runs)
    nz, nt = _traces(model, null_all)
    ntr_all = detect.run(det, nz, nt)
    null = null_all.head(runs)
    ntr = dataclasses.replace(ntr_all, **{f.name: getattr(ntr_all, f.name)[:runs]
                                          for f in dataclasses.fields(ntr_all)})
    n_def, n_alarm = int(ntr_all.defined.sum()), int(ntr_all.alarm.sum())
    fa = n_alarm / n_def if n_def else math.nan
    lo, hi = run_interval(ntr_all)
    # A simulated threshold carries the calibration runs' own Monte Carlo error: the target lies within
    # the measured rate's interval widened by it (chi2's quantile is exact, so nothing to add).
    cal_lo, cal_hi, rel_cal = math.nan, math.nan, 0.0
    if detector != "chi2":
        ctr = detect.run(det, cz, ct)
        cal_lo, cal_hi = run_interval(ctr)
        cal_rate = detect.false_alarm_rate(ctr)
        rel_cal = (cal_hi - cal_lo) / (2 * 1.96) / cal_rate if cal_rate > 0 else 0.0
    half = 1.96 * math.hypot((hi - lo) / (2 * 1.96), fa * rel_cal)
    res: dict[str, Any] = {
        "scenario": sc.name, "detector": detector, "threshold": threshold, "runs": runs, "steps": n_steps,
        "seed": sc.seed, "onset_step": start,
        "target_false_alarm_rate": target_rate,
        "false_alarm_rate": fa, "false_alarm_interval_95": [lo, hi], "false_alarms": n_alarm,
        "false_alarm_interval_95_with_calibration": [max(0.0, fa - half), fa + half],
        "tested_steps": n_def, "false_alarm_runs": fa_runs,
        "target_arl0": 1.0 / target_rate, "arl0": n_def / n_alarm if n_alarm else None,
        "arl0_interval_95": [1.0 / hi if hi > 0 else None, 1.0 / lo if lo > 0 else None],
        "residual": "one-step predictor, z = r^T Sigma^-1 r (chi-square, n_x dof, per test)",
        "calibration": {"runs": cal_runs, "seed": cal_seed,
                        "rate_interval_95": [cal_lo, cal_hi] if detector != "chi2" else None,
                        "method": {"chi2": "exact chi-square quantile (scipy.stats.chi2)",
                                   "window_chi2": "empirical quantile of the windowed statistic on attack-free runs",
                                   "cusum": "bisection of h to the attack-free runs' mean time between alarms"}
                        [detector]},
        "attacks": {},
    }
    if isinstance(det, detect.WindowChi2):
        res["window"] = window
    if isinstance(det, detect.Cusum):
        res["bias"] = b
    kept: dict[str, Raw] = {}
    for name in attacks:
        t = simulate(attacked(base, sc, name, det, start), runs=runs)
        fig, raw = _attack_figures(name, det, model, t, null, ntr, start)
        if name == "stealthy":
            fig["max_statistic_over_threshold"] = (fig["max_statistic_after_onset"] / threshold
                                                   if fig["max_statistic_after_onset"] is not None else None)
        res["attacks"][name] = fig
        kept[name] = raw
    if roc:
        res["roc"] = []
        for scale in ROC_SCALES:
            d2 = detect.make(detector, threshold * scale, sc.n_x, window, b)
            ntr2 = detect.run(d2, nz, nt)
            row: RocRow = {"threshold": threshold * scale, "false_alarm_rate": detect.false_alarm_rate(ntr2),
                           "detection_probability": {}}
            for name, (z, tested, onsets, att_runs) in kept.items():
                hit, _ = _after(detect.run(d2, z, tested).alarm, onsets)
                n_att = int(att_runs.sum())
                row["detection_probability"][name] = float((hit & att_runs).sum() / n_att) if n_att else None
            res["roc"].append(row)
    return res


def verdict(name: str, fig: AttackFigures) -> str:
    """One line from the numbers: seen (well above chance), barely, or not at all."""
    pd, pc = fig["detection_probability"], fig["chance_detection_probability"]
    if pd is None:
        return "never attacked"
    gap = pd - (pc or 0.0)
    if gap >= 0.5:
        what = "detected"
    elif gap >= 0.1:
        what = "partly detected"
    else:
        what = "not detected beyond chance"
    dmg = fig.get("damage_ratio")
    tail = f"; E||x||^2 {dmg:.3g} x the noise floor" if dmg is not None else ""
    return f"{what} (P_D {pd:.3f} vs chance {pc:.3f}){tail}"
