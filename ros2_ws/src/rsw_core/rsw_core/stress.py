"""Does the guarantee hold? Monte Carlo under an attack model, beside Bernoulli at the same mean rates.

The paper's psi bounds E||x(k)||^2 asymptotically for independent Bernoulli attacks with the
design rates. `stress` runs the reference simulator under another model, then under the paper's
Bernoulli model with that model's mean rates (nominal where the model defines one, else measured),
with the same seed, and reports E||x(k)||^2 against psi, the fraction of runs whose tail exceeds
psi, the worst run, what the attack actually did, and whether the online monitor noticed.
Under the time law psi bounds the augmented state [x(k); xbar(k-1)] of Theorem 1, so that is
what is compared (see bounded_sq).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, NotRequired, TypedDict

import numpy as np
import yaml

from rsw_core import attack_models, control
from rsw_core import scenario as scn
from rsw_core.linalg import sqnorm
from rsw_core.psi import Bound, applicable_bound
from rsw_core.scenario import Scenario, ScenarioError
from rsw_core.simulate import Trajectories, monitor_run, simulate

if TYPE_CHECKING:
    from rsw_core.moments import McComparison  # for annotations only: exact_figures imports moments lazily


def models() -> tuple[str, ...]:
    """The --attack choices: the paper's attacks, every other registered DoS and deception model, adaptive."""
    others = [n for kind in attack_models.KINDS for n in attack_models.registry(kind) if n != attack_models.DEFAULT]
    return (attack_models.DEFAULT, *others, "adaptive")


MODELS = models()
ATTACK_KEYS = {"alpha_bar", "beta_bar", "gamma", "generator", "bound_form"}
TAIL_FRACTION = 0.25


class TailMetrics(TypedDict):
    """Tail figures of what psi bounds (over the last TAIL_FRACTION of the steps) against the threshold."""

    tail_steps: int
    tail_ms: float
    plant_tail_ms: float  # the same over ||x(k)||^2 alone, for reference
    max_ms_in_tail: float
    final_ms: float
    bound_holds_in_mean: bool
    runs_exceeding: int
    fraction_exceeding: float
    fraction_exceeding_ci95: list[float]  # [low, high], normal approximation
    worst_run: int
    worst_run_tail_ms: float
    worst_run_max_sq: float
    run_tail_ms_p50: float
    run_tail_ms_p95: float


class MonitorStats(TypedDict):
    """Would the online monitor have noticed: fractions of runs with each alarm, final estimates."""

    runs_with_dos_alarm: float
    runs_with_deception_alarm: float
    runs_with_bound_alarm: float
    median_first_dos_alarm_k: float | None
    final_dos_rate_mean: float
    final_deception_rate_mean: float


class ModelResult(TailMetrics):
    """One side of a stress study (the model, or its Bernoulli twin)."""

    attack: dict[str, float]  # attack_stats: common rates plus the model's own statistics (keys vary by model)
    exact: McComparison  # moments.beside_mc's comparison, with tail figures when covered
    monitor: NotRequired[MonitorStats]


class Curves(TypedDict):
    """`stress()`'s curves for the figure: numpy arrays over k = 0..N, not JSON."""

    k: np.ndarray  # (N+1,) steps
    model_ms: np.ndarray  # (N+1,) mean of what psi bounds under the model
    baseline_ms: np.ndarray  # (N+1,) the same under its Bernoulli twin
    worst: np.ndarray  # (N+1,) the model's worst run
    sample_time: float  # [s] per step
    model_exact: NotRequired[np.ndarray]  # (N+1,) exact curves where rsw_core.moments covers the side
    baseline_exact: NotRequired[np.ndarray]


class StressResult(TypedDict):
    """`stress()`'s result: JSON-ready but for `_curves` (numpy arrays for the figure)."""

    scenario: str
    law: str
    seed: int
    runs: int
    steps: int
    model: str
    params: dict[str, Any]
    attack: dict[str, Any]  # the model's scenario attack section
    baseline_attack: dict[str, Any]  # its Bernoulli twin's
    design_rates: dict[str, float]
    psi: float | None
    threshold: float
    psi_source: str
    quantity: str
    model_result: ModelResult
    baseline_result: ModelResult
    notes: list[str]
    _curves: Curves
    seconds: NotRequired[float]  # added by callers that time the study
# Under the mixed law Theorem 3 claims asymptotic stability (psi = 0): a run "exceeds" when its tail
# mean ||x||^2 is above this fraction of ||x0||^2.


def parse_params(items: list[str]) -> dict[str, Any]:
    """KEY=VALUE pairs; values are YAML scalars (5, 0.2, after_switch, null)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ScenarioError("--param", f"expected KEY=VALUE, got {item!r}")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ScenarioError(f"--param {key}", f"value {value!r} is not a number or word") from None
    return out


def lyapunov_P(sc: Scenario) -> tuple[np.ndarray, str]:
    """P_p for the adaptive deception: the scenario's controller.P, else Theorem 1's certificate for its K."""
    if sc.P is not None:
        return sc.P, "controller.P of the scenario"
    from rsw_core import lmi

    r = lmi.theorem1(sc, diagnose=False)
    if not r.feasible or r.P is None:
        raise ScenarioError("controller.P", "the adaptive deception needs the controller's P_p and Theorem 1 is "
                                            f"infeasible for these gains ({r.status}); set controller.P")
    return np.stack([(p + p.T) / 2 for p in r.P]), "Theorem 1 certificate for the scenario's gains"


def with_model(sc: Scenario, model: str, params: dict[str, Any]) -> tuple[Scenario, list[str]]:
    """The scenario under `model` with `params` (attack-level keys go to attack, the rest to the model)."""
    if model not in models():
        raise ScenarioError("--attack", f"must be one of {', '.join(models())}; got {model!r}")
    data = sc.to_dict()
    att = data["attack"]
    notes: list[str] = []
    model_params = {k: v for k, v in params.items() if k not in ATTACK_KEYS}
    att.update({k: v for k, v in params.items() if k in ATTACK_KEYS})
    if model != attack_models.DEFAULT and model in attack_models.DOS_MODELS:
        att["dos"] = {"model": model, **model_params}
    elif model != attack_models.DEFAULT and model in attack_models.DECEPTION_MODELS:
        att["deception"] = {"model": model, **model_params}
        att.setdefault("dependent", False)
    elif model_params:
        bad = sorted(model_params)[0]
        allowed = ", ".join(sorted(ATTACK_KEYS))
        raise ScenarioError(f"--param {bad}", f"is not a parameter of model {model!r} (allowed: {allowed})")
    if model == "adaptive":
        att["generator"] = "adaptive"
        P, source = lyapunov_P(sc)
        data["controller"]["P"] = P.tolist()
        notes.append(f"adaptive deception against V(x) = x^T P_p x from the {source}")
    return scn.from_dict(data), notes


def baseline(sc: Scenario, model_sc: Scenario, alpha: float, beta: float) -> Scenario:
    """The paper's Bernoulli attacks with the given mean rates and the original scenario's generator."""
    data = model_sc.to_dict()
    att = data["attack"]
    att.pop("dos", None)
    att.pop("deception", None)
    att["generator"] = sc.attack.generator if sc.attack.generator != "adaptive" else "ball"
    if sc.attack.constant is not None:
        att["constant"] = list(sc.attack.constant)
    att["alpha_bar"], att["beta_bar"] = float(alpha), float(beta)
    if att.get("dependent") and alpha + beta > 1.0:
        att["dependent"] = False
    return scn.from_dict(data)


def attack_stats(sc: Scenario, t: Trajectories) -> dict[str, float]:
    """What the attack did: mean rates, DoS burst lengths, the worst DoS count in any design window."""
    beta, alpha = t.beta, t.alpha
    padded = np.concatenate([np.zeros((beta.shape[0], 1), bool), beta, np.zeros((beta.shape[0], 1), bool)], axis=1)
    d = np.diff(padded.astype(np.int8), axis=1)
    lengths = np.flatnonzero(d.ravel() == -1) - np.flatnonzero(d.ravel() == 1)
    out: dict[str, float] = {  # counts (dos_bursts, max_burst) stay int
        "dos_rate": float(beta.mean()), "deception_rate": float(alpha.mean()),
        "deception_delivered_rate": float((alpha & ~beta).sum() / max(1, (~beta).sum())),
        "dos_bursts": int(lengths.size), "mean_burst": float(lengths.mean()) if lengths.size else 0.0,
        "max_burst": int(lengths.max()) if lengths.size else 0,
        "max_x_a_norm": float(np.sqrt(sqnorm(t.x_a)[alpha].max())) if alpha.any() else 0.0,
    }
    out.update(attack_models.model_of("dos", sc.attack.dos).stats(sc.attack.dos, beta))
    out.update(attack_models.model_of("deception", sc.attack.deception).stats(sc.attack.deception, alpha))
    return out


def bounded_sq(sc: Scenario, t: Trajectories) -> np.ndarray:
    """(R, N+1) squared norm of what psi bounds: ||xtilde(k)||^2 = ||x(k)||^2 + ||xbar(k-1)||^2 (time law).

    Theorem 1's V and psi live on the augmented state xtilde = [x(k); xbar(k-1)], so E||x(k)||^2
    below psi would not show the bound holds; under the mixed law (psi = 0) it is ||x(k)||^2.
    """
    sq = sqnorm(t.x)
    if sc.switching.law != "time":
        return sq
    out = sq.copy()
    xbar = np.broadcast_to(sc.xbar0, t.x[:, 0].shape).copy()
    sbar = t.sigma[:, 0].copy()
    out[:, 0] += sqnorm(xbar)
    for k in range(t.beta.shape[1]):  # replay the controller's hold (eq. 3) on the recorded channel
        measured = np.where(t.alpha[:, k, None], t.x_a[:, k], t.x[:, k])
        xbar, sbar = control.hold(~t.beta[:, k], measured, t.sigma[:, k], xbar, sbar)
        out[:, k + 1] += sqnorm(xbar)
    return out


def metrics(sq: np.ndarray, bound: Bound, plant_sq: np.ndarray) -> TailMetrics:
    """Tail figures of sq (what psi bounds) against the threshold; plant_sq = ||x(k)||^2 for reference."""
    n = sq.shape[1]
    tail = max(1, round(TAIL_FRACTION * n))
    run_tail = sq[:, n - tail:].mean(axis=1)
    ms = sq.mean(axis=0)
    worst = int(np.argmax(run_tail))
    exceed = run_tail > bound.threshold
    p = float(exceed.mean())
    half = 1.96 * math.sqrt(p * (1 - p) / len(run_tail)) if len(run_tail) else 0.0
    return {
        "tail_steps": int(tail),
        "tail_ms": float(ms[n - tail:].mean()),
        "plant_tail_ms": float(plant_sq[:, n - tail:].mean()),
        "max_ms_in_tail": float(ms[n - tail:].max()),
        "final_ms": float(ms[-1]),
        "bound_holds_in_mean": bool(ms[n - tail:].max() <= bound.threshold),
        "runs_exceeding": int(exceed.sum()),
        "fraction_exceeding": p,
        "fraction_exceeding_ci95": [max(0.0, p - half), min(1.0, p + half)],
        "worst_run": worst,
        "worst_run_tail_ms": float(run_tail[worst]),
        "worst_run_max_sq": float(sq[worst].max()),
        "run_tail_ms_p50": float(np.percentile(run_tail, 50)),
        "run_tail_ms_p95": float(np.percentile(run_tail, 95)),
    }


def monitor_stats(sc: Scenario, t: Trajectories) -> MonitorStats:
    """Would the online monitor have noticed? Fraction of runs with each alarm, and its final estimates."""
    mon = monitor_run(sc, t)
    alarm = mon["alarm"]
    first = np.where((alarm & 1).any(axis=1), np.argmax(alarm & 1, axis=1), -1)
    return {
        "runs_with_dos_alarm": float(((alarm & 1) != 0).any(axis=1).mean()),
        "runs_with_deception_alarm": float(((alarm & 2) != 0).any(axis=1).mean()),
        "runs_with_bound_alarm": float(((alarm & 4) != 0).any(axis=1).mean()),
        "median_first_dos_alarm_k": float(np.median(first[first >= 0])) if (first >= 0).any() else None,
        "final_dos_rate_mean": float(np.nanmean(mon["dos_rate"][:, -1])),
        "final_deception_rate_mean": float(np.nanmean(mon["deception_rate"][:, -1])),
    }


def stress(sc: Scenario, model: str, params: dict[str, Any], runs: int = 1000, steps: int | None = None,
           psi: float | None = None, with_monitor: bool = True,
           simulate_runs: Callable[[Scenario, int], Trajectories] | None = None) -> StressResult:
    """The model beside its Bernoulli twin: JSON-ready results plus the curves (under '_curves').

    `simulate_runs(sc, R)` stands in for `simulate(sc, runs=R)` (rsw_analysis.cluster runs it as
    batches on Dask workers); it must return the same trajectories, so the result is the same.
    """
    run = simulate_runs or (lambda s, r: simulate(s, runs=r))
    if steps is not None:
        sc = sc.with_overrides(steps=steps)
    if runs < 1:
        raise ScenarioError("--runs", f"must be >= 1, got {runs}")
    msc, notes = with_model(sc, model, params)
    t = run(msc, runs)
    st = attack_stats(msc, t)
    dos, dec = msc.attack.dos, msc.attack.deception
    b_nom, b_note = attack_models.model_of("dos", dos).twin_rate(dos, msc.attack.beta_bar, st["dos_rate"])
    a_nom, a_note = attack_models.model_of("deception", dec).twin_rate(dec, msc.attack.alpha_bar,
                                                                       st["deception_rate"])
    notes.extend(n for n in (b_note, a_note) if n is not None)
    bsc = baseline(sc, msc, a_nom, b_nom)
    tb = run(bsc, runs)
    bound = applicable_bound(sc, psi)
    sq_m, sq_b = bounded_sq(msc, t), bounded_sq(bsc, tb)
    def side(scx: Scenario, tr: Trajectories, sq: np.ndarray, stats: dict[str, float]) -> ModelResult:
        out = ModelResult(**metrics(sq, bound, sqnorm(tr.x)), attack=stats,  # type: ignore[typeddict-item]
                          exact=exact_figures(scx, sq, bound))  # (mypy: `monitor` is set below, or absent)
        if with_monitor:
            out["monitor"] = monitor_stats(scx, tr)
        return out

    model_res, base_res = side(msc, t, sq_m, st), side(bsc, tb, sq_b, attack_stats(bsc, tb))
    curves: Curves = {"k": np.arange(sc.steps + 1), "model_ms": sq_m.mean(axis=0),
                      "baseline_ms": sq_b.mean(axis=0), "worst": sq_m[model_res["worst_run"]],
                      "sample_time": sc.sample_time}
    sides: tuple[tuple[ModelResult, Literal["model_exact", "baseline_exact"]], ...] = (
        (model_res, "model_exact"), (base_res, "baseline_exact"))
    for r, name in sides:
        if r["exact"]["covered"]:
            curves[name] = np.array([np.nan if v is None else v for v in r["exact"]["ms_xtilde"]], dtype=float)
    return StressResult(
        scenario=sc.name, law=sc.switching.law, seed=sc.seed, runs=runs, steps=sc.steps,
        model=model, params=params, attack=msc.to_dict()["attack"], baseline_attack=bsc.to_dict()["attack"],
        design_rates=dict(zip(("alpha_bar", "beta_bar"), sc.design_rates, strict=True)),
        psi=bound.psi, threshold=bound.threshold, psi_source=bound.source,
        quantity="E||xtilde(k)||^2, xtilde = [x(k); xbar(k-1)]" if sc.switching.law == "time" else "E||x(k)||^2",
        model_result=model_res, baseline_result=base_res, notes=notes, _curves=curves)


def exact_figures(sc: Scenario, sq: np.ndarray, bound: Bound) -> McComparison:
    """The exact E||xtilde(k)||^2 (rsw_core.moments) beside the Monte Carlo mean of sq, with its tail figures."""
    from rsw_core import moments

    if sc.switching.law != "time":
        return {"covered": False, "what": f"switching law {sc.switching.law!r} picks modes from the state"}
    se = sq.std(axis=0, ddof=1) / math.sqrt(sq.shape[0]) if sq.shape[0] > 1 else np.full(sq.shape[1], np.nan)
    ex = moments.beside_mc(sc, sq.mean(axis=0), se, quantity="ms_xtilde")
    if ex["covered"]:
        n = sq.shape[1]
        tail = np.array(ex["ms_xtilde"][n - max(1, round(TAIL_FRACTION * n)):], dtype=float)
        ex.update({"tail_ms": float(tail.mean()), "max_ms_in_tail": float(tail.max()),
                   "bound_holds_in_mean": bool(tail.max() <= bound.threshold)})
    return ex


def verdict(res: StressResult) -> str:
    """One line: does the bound hold in the mean, and in what fraction of runs does the tail exceed it."""
    if res["psi"] is None:
        return "no designed psi to test against"
    m, b = res["model_result"], res["baseline_result"]
    holds = "holds" if m["bound_holds_in_mean"] else "BREAKS"
    q = "E||xtilde||^2" if res["law"] == "time" else "E||x||^2"
    return (f"bound {holds} in the mean under {res['model']} (max {q} in the tail {m['max_ms_in_tail']:.4g} "
            f"vs threshold {res['threshold']:.4g}); {100 * m['fraction_exceeding']:.1f}% of runs' tails exceed it "
            f"(Bernoulli twin: {100 * b['fraction_exceeding']:.1f}%)")
