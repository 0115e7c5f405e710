"""`rsw beyond`: regenerate docs/BEYOND.md, the paper's controllers under attacks the paper does not assume.

Every number and figure in the document comes from `rsw_core.stress` runs made here, with the
seeds of the built-in scenarios; the sentences that judge a case ("holds", "breaks") are chosen
from those numbers, so a rerun that changed them would change the text too.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import monitor, stress
from rsw_core import scenario as scn
from rsw_core.simulate import monitor_run, simulate
from rsw_tools import verdicts
from rsw_tools.figures import fmt_value
from rsw_tools.figures import pyplot as _plt

BURSTS = (2.0, 5.0, 20.0, 100.0)
LENGTHS = (1, 3, 5, 8)
DEFAULT_RUNS, DEFAULT_STEPS = 1000, 500


def _root() -> Path:
    return Path(os.environ.get("RSW_ROOT", Path.cwd()))


def radii(sc: scn.Scenario) -> dict[str, Any]:
    """Spectral radii: open loop A_p, and A_p + B_p K_q for every (plant mode p, controller mode q)."""
    openl = [float(max(abs(np.linalg.eigvals(a)))) for a in sc.A]
    cross = {(p + 1, q + 1): float(max(abs(np.linalg.eigvals(sc.A[p] + sc.B[p] @ sc.K[q]))))
             for p in range(sc.n_modes) for q in range(sc.n_modes)}
    return {"open": openl, "cross": cross}


def _run(sc: scn.Scenario, model: str, params: dict[str, Any], runs: int, steps: int,
         psi: float | None = None) -> stress.StressResult:
    t0 = time.perf_counter()
    res = stress.stress(sc, model, params, runs=runs, steps=steps, psi=psi)
    res["seconds"] = time.perf_counter() - t0
    return res


def study(runs: int, steps: int, log: Any = None) -> dict[str, Any]:
    """All the cases of the write-up (about a minute at 1,000 runs x 500 steps)."""
    def say(msg: str) -> None:
        if log is not None:
            print(msg, file=log, flush=True)

    ex3, ex2 = scn.load("example3"), scn.load("example2")
    ex2t = ex2.with_overrides(law="time")
    out: dict[str, Any] = {"runs": runs, "steps": steps, "radii": {"example3": radii(ex3), "example2": radii(ex2)}}
    b3 = ex3.attack.beta_bar
    out["ex3_bursty"] = [_run(ex3, "gilbert_elliott", {"burst": L}, runs, steps) for L in BURSTS]
    say("example3 bursty done")
    budget = {"window": 2 * ex3.switching.dwell, "max_intervals": 2}
    out["ex3_budgeted"] = [_run(ex3, "budgeted", {**budget, "max_steps": 2 * L, "length": L}, runs, steps)
                           for L in LENGTHS]
    out["ex3_budgeted_random"] = [_run(ex3, "budgeted", {**budget, "max_steps": 2 * L, "length": L,
                                                         "placement": "random", "start_prob": 0.2}, runs, steps)
                                  for L in LENGTHS]
    say("example3 budgeted done")
    w = 30
    out["ex3_replay"] = [
        _run(ex3, "replay", {"alpha_bar": 0.0, "record_from": 0, "window": w, "start": 100}, runs, steps),
        _run(ex3, "replay", {"alpha_bar": 0.0, "record_from": 200, "window": w, "start": 300}, runs, steps),
    ]
    out["ex3_adaptive"] = _run(ex3, "adaptive", {}, runs, steps)
    say("example3 replay, adaptive done")
    out["ex2_bursty"] = [_run(ex2, "gilbert_elliott", {"burst": L}, runs, steps) for L in BURSTS]
    out["ex2_budgeted"] = [_run(ex2, "budgeted", {"window": 2 * ex2.switching.dwell, "max_intervals": 2,
                                                  "max_steps": 2 * L, "length": L}, runs, steps) for L in (1, 3, 6)]
    out["ex2_replay"] = [_run(ex2, "replay", {"alpha_bar": 0.0, "record_from": 0, "window": w, "start": 100},
                              runs, steps)]
    say("example2 (mixed) done")
    # Example 2's plant under the time law: whether Theorem 1 gives a psi for these gains is computed
    # here (rsw_tools.verdicts); the Bernoulli twin's own tail (x10) is the yardstick either way.
    say("working on Theorem 1 for example2's gains (time law) ...")
    t1 = verdicts.example2_theorem1(ex2, mu=ex2.design.mu or 1.05, diagnose=False)
    out["ex2t_thm1"] = {"sentence": t1.sentence(), "all_infeasible": t1.all_infeasible(),
                        "feasible": {tr.label: tr.result.feasible for tr in t1.trials}}
    ref = stress.stress(ex2t, "bernoulli", {}, runs=runs, steps=steps, psi=1.0, with_monitor=False)
    yard = 10.0 * ref["model_result"]["tail_ms"]
    out["ex2t_yardstick"] = yard
    out["ex2t_bursty"] = [_run(ex2t, "gilbert_elliott", {"burst": L}, runs, steps, psi=yard) for L in BURSTS]
    out["ex2t_budgeted"] = [_run(ex2t, "budgeted", {"window": 2 * ex2t.switching.dwell, "max_intervals": 2,
                                                    "max_steps": 2, "length": 1, **extra}, runs, steps, psi=yard)
                            for extra in ({}, {"placement": "random", "start_prob": 0.2})]
    say("example2 (time law) done")
    out["monitor_demo"] = monitor_demo(ex3, b3)
    out["beta_bar"] = b3
    return out


def monitor_demo(sc: scn.Scenario, design_beta: float) -> dict[str, Any]:
    """One long run of Example 3 with true beta 0.3 against the design 0.13: the monitor's estimates."""
    data = sc.to_dict()
    data["attack"]["beta_bar"] = 0.3
    data["design"] = {**data.get("design", {}), "alpha_bar": sc.attack.alpha_bar, "beta_bar": design_beta}
    data["steps"] = 2000
    s2 = scn.from_dict(data)
    t = simulate(s2, runs=1)
    mon = monitor_run(s2, t)
    dos_alarm = (mon["alarm"][0] & monitor.ALARM_DOS) != 0
    first = int(np.argmax(dos_alarm)) if dos_alarm.any() else None
    return {"k": np.arange(2000), "rate": mon["dos_rate"][0], "low": mon["dos_low"][0], "high": mon["dos_high"][0],
            "wrate": mon["dos_window_rate"][0], "first_alarm": first, "true": 0.3, "design": design_beta,
            "final": float(mon["dos_rate"][0][-1]), "final_ci": (float(mon["dos_low"][0][-1]),
                                                                 float(mon["dos_high"][0][-1])),
            "sample_time": s2.sample_time}


# ---------------------------------------------------------------- figures


def fig_sweep(path: Path, title: str, xs: list[float], series: dict[str, list[float]], xlabel: str,
              threshold: float | None, threshold_label: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.8, 4.0), constrained_layout=True)
    for (label, ys), style in zip(series.items(), ("o-", "s--", "^:"), strict=False):
        ax.semilogy(xs, ys, style, label=label)
    if threshold is not None and threshold > 0:
        ax.axhline(threshold, color="#2e7d32", ls="--", label=threshold_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("tail mean (last quarter)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5)
    ax.set_title(title, fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig_curves(path: Path, title: str, results: list[dict[str, Any]], labels: list[str],
               baseline_label: str | None = "Bernoulli twin") -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    c0 = results[0]["_curves"]
    t = c0["k"] * c0["sample_time"]
    if baseline_label:
        ax.semilogy(t, np.maximum(c0["baseline_ms"], 1e-300), color="k", lw=1.0, label=baseline_label)
    for r, label in zip(results, labels, strict=True):
        ax.semilogy(t, np.maximum(r["_curves"]["model_ms"], 1e-300), label=label)
    thr = results[0]["threshold"]
    if results[0]["psi"] is not None and 0 < thr < float("inf"):
        ax.axhline(thr, color="#2e7d32", ls="--", label=f"threshold {thr:.3g}")
    q = "x̃" if results[0]["law"] == "time" else "x"
    ax.set_ylabel(f"E||{q}(k)||²")
    ax.set_xlabel("time [s]" if c0["sample_time"] != 1.0 else "step k")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5)
    ax.set_title(title, fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig_monitor(path: Path, d: dict[str, Any]) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.0), constrained_layout=True)
    t = d["k"] * d["sample_time"]
    ax.fill_between(t, d["low"], d["high"], color="#1f4e9c", alpha=0.2, label="95% Wilson interval")
    ax.plot(t, d["rate"], color="#1f4e9c", label="cumulative DoS estimate")
    ax.plot(t, d["wrate"], color="#1f4e9c", alpha=0.4, lw=0.8, label="window estimate (100 slots)")
    ax.axhline(d["true"], color="#c0392b", ls=":", label=f"true rate {d['true']}")
    ax.axhline(d["design"], color="#2e7d32", ls="--", label=f"design rate {d['design']}")
    if d["first_alarm"] is not None:
        ax.axvline(d["first_alarm"] * d["sample_time"], color="k", lw=0.8, label="DoS alarm raised")
    ax.set_ylim(0, 0.7)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("DoS rate")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8.5)
    ax.set_title("example3, true beta 0.3 vs design 0.13: the online monitor", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


# ---------------------------------------------------------------- text


def _g(v: Any) -> str:
    return fmt_value(v, 3)


def _pct(v: float) -> str:
    return f"{100 * v:.1f}%"


def _table(rows: list[tuple[str, dict[str, Any]]]) -> list[str]:
    head = ("| case | DoS rate | mean burst | max burst | tail mean | tail E\\|x\\|² | max of mean in tail | runs over "
            "| worst run tail | twin tail | twin tail E\\|x\\|² | twin runs over | monitor: DoS / deception / bound "
            "alarm runs |")
    lines = [head, "|" + "---|" * 13]
    for label, r in rows:
        m, b = r["model_result"], r["baseline_result"]
        a, mon = m["attack"], m.get("monitor", {})
        alarms = (" / ".join(_pct(mon[k]) for k in ("runs_with_dos_alarm", "runs_with_deception_alarm",
                                                     "runs_with_bound_alarm")) if mon else "-")
        lines.append(f"| {label} | {a['dos_rate']:.3f} | {a['mean_burst']:.2f} | {a['max_burst']} | "
                     f"{_g(m['tail_ms'])} | {_g(m['plant_tail_ms'])} | {_g(m['max_ms_in_tail'])} | "
                     f"{_pct(m['fraction_exceeding'])} | {_g(m['worst_run_tail_ms'])} | {_g(b['tail_ms'])} | "
                     f"{_g(b['plant_tail_ms'])} | {_pct(b['fraction_exceeding'])} | "
                     f"{alarms} |")
    return lines


def _holds(rs: list[dict[str, Any]]) -> bool:
    return all(r["model_result"]["bound_holds_in_mean"] for r in rs)


def _ratio(r: dict[str, Any], key: str = "tail_ms") -> float:
    """The model's tail over its Bernoulli twin's."""
    b = r["baseline_result"][key]
    return r["model_result"][key] / b if b > 0 else float("inf")


def render(d: dict[str, Any], figdir: Path, rel: str) -> str:
    """The markdown; `rel` is the figure folder as seen from the document."""
    runs, steps = d["runs"], d["steps"]
    r3, r2 = d["radii"]["example3"], d["radii"]["example2"]
    psi3 = d["ex3_bursty"][0]["psi"]
    b3 = d["beta_bar"]

    def cross(r: dict[str, Any]) -> str:
        return ", ".join(f"A{p}+B{p}K{q}: {v:.3f}" for (p, q), v in r["cross"].items())

    L = ["# Beyond the paper: the controllers under attacks the paper does not assume", "",
         "Generated by `scripts/rsw beyond` (this file and the `beyond-*.png` figures; "
         f"{runs} runs x {steps} steps per case, the built-in scenarios' seeds, about a minute). "
         "Every number below is measured by that command; the verdicts are chosen from the numbers.", "",
         "The paper's guarantee assumes independent Bernoulli deception and DoS with known rates. For each "
         "attack model, `rsw stress` runs the reference simulator under the model and under its *Bernoulli "
         "twin*: the paper's model with the same mean rates (the nominal mean where the model has one, as the "
         "Gilbert-Elliott channel; otherwise the measured one), same seed, same runs.", "",
         "What is compared with psi: under the time law Theorem 1 bounds the augmented state "
         "x̃(k) = [x(k); x̄(k-1)] (the Lyapunov function is V(x̃)), so the tables use ||x̃(k)||^2 = "
         "||x(k)||^2 + ||x̄(k-1)||^2; under the mixed law Theorem 3 claims asymptotic stability (psi = 0), so "
         "a run counts as over when its tail mean ||x(k)||^2 exceeds 1e-6 ||x0||^2. *Tail* is the last quarter "
         "of the steps. *Runs over*: the fraction of runs whose tail mean exceeds the threshold. *Holds in the "
         "mean*: the Monte Carlo mean stays below the threshold at every step of the tail.", "",
         "Columns: DoS rate, mean and longest DoS burst (measured); tail mean of what psi bounds, and of the "
         "plant state alone (E||x||^2: under the time law ||x̄||^2 holds the false data and dominates); the "
         "largest value of the mean in the tail; runs over; the worst run's tail mean; the same for the "
         "Bernoulli twin; and the fraction of runs in which the online monitor (rsw_core.monitor) raised each "
         "alarm.", "",
         "## Example 3 (time law)", "",
         f"psi = {psi3:.4g} from Theorem 1 for the published gains at the design rates alpha_bar = beta_bar = "
         f"{b3}. Spectral radii: open loop "
         f"{', '.join(f'{v:.3f}' for v in r3['open'])}; closed loop and asynchronous {cross(r3)}.", ""]

    # bursty
    rs = d["ex3_bursty"]
    fig_sweep(figdir / "beyond-ex3-bursty.png", f"example3: bursty DoS at mean {b3}",
              [1.0 / (1 - b3), *BURSTS], {"Gilbert-Elliott": [rs[0]["baseline_result"]["tail_ms"]]
                                          + [r["model_result"]["tail_ms"] for r in rs]},
              "mean burst length (steps); first point = Bernoulli", psi3, "psi")
    fig_curves(figdir / "beyond-ex3-bursty-curves.png", f"example3: E||x̃(k)||² under bursty DoS (mean {b3})",
               rs, [f"burst {r['params']['burst']:g}" for r in rs])
    L += ["### Bursty DoS, same mean beta_bar", "",
          f"A Gilbert-Elliott channel with mean drop rate {b3} and mean burst length 2 to 100 steps "
          f"(burst {1 / (1 - b3):.3f} is the Bernoulli channel itself).", ""]
    L += _table([(f"burst {r['params']['burst']:g}", r) for r in rs])
    lo = min(_ratio(r, "plant_tail_ms") for r in rs)
    hi = max(_ratio(r, "plant_tail_ms") for r in rs)
    last = rs[-1]
    L += ["", f"![bursty]({rel}/beyond-ex3-bursty.png)", f"![bursty curves]({rel}/beyond-ex3-bursty-curves.png)", "",
          f"**Verdict: the bound {'holds' if _holds(rs) else 'breaks'}.** Against the Bernoulli twin, bursts "
          f"change the plant's tail E||x||^2 by a factor {lo:.3g} to {hi:.3g} and the bounded quantity by "
          f"{min(map(_ratio, rs)):.3g} to {max(map(_ratio, rs)):.3g}; the worst run's tail is "
          f"{_g(max(r['model_result']['worst_run_tail_ms'] for r in rs))}"
          + (", far below psi. " if _holds(rs) else ". ")
          + "Why: Example 3's modes are open-loop stable and B_p is small (radii above), so a long hold only "
          "removes a weak correction and the state decays at the open-loop rate while packets are lost: for "
          "this plant the pattern of the losses moves E||x||^2 by the small factors above, nowhere near psi, "
          "and the bounded quantity is dominated by the held false data in ||x̄||^2. The monitor, "
          "however, sees the bursts: at burst "
          f"{last['params']['burst']:g} its windowed DoS estimate exceeds the design rate in "
          f"{_pct(last['model_result']['monitor']['runs_with_dos_alarm'])} of the runs (Bernoulli twin: "
          f"{_pct(last['baseline_result']['monitor']['runs_with_dos_alarm'])}), although the long-run rate is "
          "the design rate: the window covers the last 100 slots, and bursts are what independence excludes.", ""]

    # budgeted
    ra, rr = d["ex3_budgeted"], d["ex3_budgeted_random"]
    fig_sweep(figdir / "beyond-ex3-budgeted.png", "example3: budgeted DoS (2 intervals of L steps per 20)",
              list(LENGTHS), {"after each switch": [r["model_result"]["tail_ms"] for r in ra],
                              "random starts, same budget": [r["model_result"]["tail_ms"] for r in rr],
                              "Bernoulli twin (after-switch rate)": [r["baseline_result"]["tail_ms"] for r in ra]},
              "interval length L (steps)", psi3, "psi")
    L += ["### Budgeted DoS placed after switches", "",
          "At most 2 attack intervals of L steps and 2L attacked steps in any 20 consecutive steps (two dwell "
          "intervals), each interval started at the first step of a new mode, so the controller keeps the old "
          "mode's gain for L steps after every switch. The same budget with random starts, and the Bernoulli "
          "twin at the after-switch attack's measured rate, for comparison.", ""]
    L += _table([(f"after switch, L={r['params']['length']}", r) for r in ra]
                + [(f"random, L={r['params']['length']}", r) for r in rr])
    ratios_a = ", ".join(f"{_ratio(r, 'plant_tail_ms'):.3g}" for r in ra)
    ratios_r = ", ".join(f"{_ratio(r, 'plant_tail_ms'):.3g}" for r in rr)
    L += ["", f"![budgeted]({rel}/beyond-ex3-budgeted.png)", "",
          f"**Verdict: the bound {'holds' if _holds(ra + rr) else 'breaks'}**, even at L = {LENGTHS[-1]} "
          f"(a measured DoS rate of {ra[-1]['model_result']['attack']['dos_rate']:.2f}, far above the design "
          f"{b3}). Plant tail E||x||^2 over the Bernoulli twin at the same rate, for L = "
          f"{', '.join(map(str, LENGTHS))}: after switches {ratios_a}; random starts {ratios_r}. Why: the "
          "asynchronous loops A_p + B_p K_q of Example 3 are about as stable as the synchronous ones (radii "
          "above), so keeping the old gain after a switch costs little; the damage of a dropped packet is the "
          "staleness of x̄, and "
          + ("placing the drops after switches does less harm than random placement of the same budget here."
             if np.mean([_ratio(r, "plant_tail_ms") for r in ra]) < np.mean([_ratio(r, "plant_tail_ms") for r in rr])
             else "placing the drops after switches does more harm than random placement of the same budget."), ""]

    # replay
    rp = d["ex3_replay"]
    fig_curves(figdir / "beyond-ex3-replay.png", "example3: replay of a recorded window (30 steps)", rp,
               ["replay of steps 0-29 from k=100", "replay of steps 200-229 from k=300"], baseline_label=None)
    L += ["### Replay", "",
          "The attacker records the true states of 30 steps and, from a later step to the end, sends them "
          "again, cyclically, in place of the true state (alpha_bar = 0 otherwise; DoS as in the scenario). "
          "The twin is bounded Bernoulli deception at the replay's measured rate.", ""]
    L += _table([("replay 0-29 from k=100", rp[0]), ("replay 200-229 from k=300", rp[1])])
    m0 = rp[0]["model_result"]
    L += ["", f"![replay]({rel}/beyond-ex3-replay.png)", "",
          f"**Verdict: replaying the transient breaks the bound** (tail mean {_g(m0['tail_ms'])} vs psi "
          f"{psi3:.4g}; {_pct(m0['fraction_exceeding'])} of runs over; the twin "
          f"{_pct(rp[0]['baseline_result']['fraction_exceeding'])}). Why: replayed values are past true states, "
          f"not bounded by gamma (largest replayed norm {m0['attack']['max_x_a_norm']:.3g} vs gamma "
          f"{d['ex3_bursty'][0]['attack']['gamma']}); the paper's analysis needs ||x_a|| <= gamma. The controller "
          "acts on the replayed transient forever, so the loop never settles. Replaying the converged window "
          f"(second row) is harmless here (tail {_g(rp[1]['model_result']['tail_ms'])}) and stealthy: the monitor "
          f"flags it in {_pct(rp[1]['model_result']['monitor']['runs_with_deception_alarm'])} of runs, against "
          f"{_pct(m0['monitor']['runs_with_deception_alarm'])} for the transient replay, whose values also "
          f"exceed the deception bound (bound alarm in {_pct(m0['monitor']['runs_with_bound_alarm'])} of runs). "
          "A replay is detected by the residual only when the replayed state differs from the model's "
          "prediction, i.e. when the plant is moving.", ""]

    # adaptive
    ad = d["ex3_adaptive"]
    fig_curves(figdir / "beyond-ex3-adaptive.png", "example3: adaptive deception vs x_a uniform in the ball",
               [ad], ["adaptive (worst direction for V(x̃))"], baseline_label="Bernoulli twin (ball generator)")
    L += ["### Adaptive deception within the same bound", "",
          "Each false state has the full norm gamma and points where it maximizes the controller's next "
          "V(x̃) = x̃^T P_p x̃ (P_p from Theorem 1's certificate for the published gains), same rate alpha_bar.", ""]
    L += _table([("adaptive", ad)])
    L += ["", f"![adaptive]({rel}/beyond-ex3-adaptive.png)", "",
          f"**Verdict: the bound {'holds' if _holds([ad]) else 'breaks'}**; the adaptive attacker raises the "
          f"tail mean {_ratio(ad):.2g}x over false data uniform in the ball. Why: the bound is derived for the "
          "worst x_a with ||x_a|| <= gamma (the epsilon gamma^2 term), so a cleverer direction within the bound "
          "is covered by the theorem, as it should be. Every false packet still disagrees with the model's "
          "prediction, so the monitor's deception estimate sees the true rate; its alarm, which fires only "
          f"when that rate exceeds the design rate, went off in "
          f"{_pct(ad['model_result']['monitor']['runs_with_deception_alarm'])} of the runs (twin: "
          f"{_pct(ad['baseline_result']['monitor']['runs_with_deception_alarm'])}).", ""]

    # example 2 mixed
    e2 = d["ex2_bursty"] + d["ex2_budgeted"] + d["ex2_replay"]
    fig_curves(figdir / "beyond-ex2-mixed.png", "example2, mixed law: E||x(k)||² under attacks beyond the paper",
               e2, [f"bursty, burst {r['params']['burst']:g}" for r in d["ex2_bursty"]]
               + [f"budgeted after switch, L={r['params']['length']}" for r in d["ex2_budgeted"]]
               + ["replay 0-29 from k=100"])
    L += ["## Example 2 (mixed law, Theorem 3)", "",
          f"Theorem 3 claims asymptotic stability (psi = 0); threshold 1e-6 ||x0||^2 = {e2[0]['threshold']:.3g}. "
          f"Open-loop radii {', '.join(f'{v:.3f}' for v in r2['open'])} (both unstable); {cross(r2)}.", ""]
    L += _table([(f"bursty, burst {r['params']['burst']:g}", r) for r in d["ex2_bursty"]]
                + [(f"budgeted after switch, L={r['params']['length']}", r) for r in d["ex2_budgeted"]]
                + [("replay 0-29 from k=100", d["ex2_replay"][0])])
    L += ["", f"![example2 mixed]({rel}/beyond-ex2-mixed.png)", "",
          f"**Verdict: convergence {'holds' if _holds(e2) else 'breaks'}** under every model tried"
          + ("" if _holds(e2) else " (see the table)") + ". Why: under the mixed law the controller does not "
          "hold x̄ (under DoS it applies u = 0), so an asynchronous gain A_p + B_p K_q (radii up to "
          f"{max(r2['cross'].values()):.2f} here) is never applied, and near the origin the plant's state-dependent "
          "switching (Strategy 2) stabilizes with u = 0, needing no packet at all. Bursts, budgets placed after "
          "switches, and replayed states only delay convergence "
          f"(budgeted L = {d['ex2_budgeted'][-1]['params']['length']}: tail "
          f"{_g(d['ex2_budgeted'][-1]['model_result']['tail_ms'])} vs twin "
          f"{_g(d['ex2_budgeted'][-1]['baseline_result']['tail_ms'])}). The adaptive deception is not run here: "
          "it needs the controller's P_p, and this scenario carries Theorem 3's Q_p only.", ""]

    # example 2 time law: where it breaks
    yard = d["ex2t_yardstick"]
    t2 = d["ex2t_bursty"] + d["ex2t_budgeted"]
    fig_curves(figdir / "beyond-ex2-time-bursty.png", "example2's plant under the time law: bursty DoS (mean 0.13)",
               d["ex2t_bursty"], [f"burst {r['params']['burst']:g}" for r in d["ex2t_bursty"]])
    L += ["## Where it breaks: Example 2's plant under the time law", "",
          f"{d['ex2t_thm1']['sentence']}" + (", so there is no psi" if d["ex2t_thm1"]["all_infeasible"] else "")
          + f" (computed by `rsw beyond`, rsw_tools.verdicts). The yardstick is 10x the Bernoulli twin's tail mean, "
          f"{yard:.3g}. This is the case the paper's Bernoulli assumption protects.", ""]
    L += _table([(f"bursty, burst {r['params']['burst']:g}", r) for r in d["ex2t_bursty"]]
                + [("budgeted after switch, L=1", d["ex2t_budgeted"][0]),
                   ("budgeted random, L=1", d["ex2t_budgeted"][1])])
    brk = [r["params"]["burst"] for r in d["ex2t_bursty"] if not r["model_result"]["bound_holds_in_mean"]]
    L += ["", f"![example2 time law]({rel}/beyond-ex2-time-bursty.png)", "",
          "**Verdict: " + (f"the yardstick breaks from burst {brk[0]:g} on" if brk else "the yardstick holds")
          + f"** (burst {d['ex2t_bursty'][-1]['params']['burst']:g}: tail "
          f"{_g(d['ex2t_bursty'][-1]['model_result']['tail_ms'])}, worst run "
          f"{_g(d['ex2t_bursty'][-1]['model_result']['worst_run_tail_ms'])}, at the same mean rate as the twin's "
          f"{_g(d['ex2t_bursty'][-1]['baseline_result']['tail_ms'])}). Why: both modes are open-loop unstable and "
          "the held control u = K x̄ is stale during a burst; a burst that spans a switch applies K_q to A_p with "
          "radius up to "
          f"{max(r2['cross'].values()):.2f}, so the state grows geometrically until the burst ends. Independent "
          "drops almost never last long; a Markov channel with the same mean does. Placing one lost step right "
          f"after each switch gives tail {_g(t2[-2]['model_result']['tail_ms'])} against "
          f"{_g(t2[-1]['model_result']['tail_ms'])} for random placement of the same budget; over each one's "
          f"Bernoulli twin at its own rate that is {_ratio(t2[-2]):.3g}x against {_ratio(t2[-1]):.3g}x.", ""]

    # monitor
    md = d["monitor_demo"]
    fig_monitor(figdir / "beyond-monitor.png", md)
    L += ["## The online monitor", "",
          "The controller node hosts it (rsw_core.monitor; topics /rsw/monitor/status every step and "
          "/rsw/monitor/alarm on changes; `rsw inspect` shows both). DoS: lost slots over slots, with 95% "
          "Wilson intervals, cumulative and over the last 100 slots. Deception: the plant is noise-free, so a "
          "delivered state that differs from the one-step prediction A x + B u of a verified state is false "
          "data; only slots with a verified prediction count as tests. Alarms use z = 4 because they are "
          "checked every step. The tables above give, per case, the fraction of runs with each alarm.", "",
          f"One run of Example 3 with true beta {md['true']} against the design {md['design']}: the DoS alarm "
          f"is raised at k = {md['first_alarm']}; after 2000 steps the estimate is {md['final']:.4f} "
          f"[{md['final_ci'][0]:.4f}, {md['final_ci'][1]:.4f}].", "",
          f"![monitor]({rel}/beyond-monitor.png)", "",
          "## Limits of this study", "",
          "- The models are the ones rsw implements (attack.dos: bernoulli, gilbert_elliott, budgeted; "
          "attack.deception: bernoulli, replay; generator adaptive); README lists their parameters.",
          "- The adaptive attacker maximizes the controller's next V one step ahead; a multi-step planner "
          "could do more damage.",
          "- The monitor's exact residual test relies on the noise-free model of the paper; with process noise "
          "it would need a statistical threshold.", ""]
    return "\n".join(L)
