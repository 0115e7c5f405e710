"""Regenerate docs/MOMENTS.md and its figures: the exact moment recursion and what it says about psi.

Every number in the document is computed here (rsw_core.moments, rsw_core.lmi, the simulator);
the derivation text is fixed. Run `python -m rsw_tools.moments_doc [--out-doc PATH] [--figures DIR]`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import lmi, moments
from rsw_core import scenario as scn
from rsw_core.linalg import sqnorm
from rsw_core.psi import applicable_bound
from rsw_core.simulate import simulate
from rsw_core.stress import bounded_sq

SWEEPS = {"alpha": [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3], "beta": [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3],
          "gamma": [0.05, 0.1, 0.13, 0.2, 0.3]}
DWELLS = (8, 10, 15, 20, 40, 100)
MC_RUNS = 10_000
COMMAND = "python -m rsw_tools.moments_doc"


def _g(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


def scenario_rows() -> list[list[str]]:
    """Every built-in scenario: covered or not, and its steady state beside psi."""
    rows = []
    for name in scn.builtin_names():
        sc = scn.load(name)
        try:
            moments.check_covered(sc)
        except moments.NotCovered as exc:
            rows.append([name, "refused: " + exc.what, "-", "-", "-", "-", "-"])
            continue
        ss = moments.steady_state(sc)
        vs = moments.versus_psi(sc, ss)
        rows.append([name, f"{sc.switching.kind}, dwell {sc.switching.dwell}", _g(ss.ms_radius), _g(ss.sup_ms_x),
                     _g(ss.sup_ms_xtilde), _g(vs["psi"]) + ("" if vs["psi"] is not None else f" ({vs['psi_source']})"),
                     _g(vs["psi_over_sup"], 3)])
    return rows


def sweep_rows(sc: scn.Scenario, param: str) -> list[dict[str, Any]]:
    rows = lmi.sweep(sc, param, SWEEPS[param], theorem=1)
    moments.beside_sweep(sc, param, rows)
    return rows


def dwell_rows(sc: scn.Scenario, psi: float | None) -> list[list[str]]:
    """The truth against the dwell time: psi does not depend on it (for dwell >= tau_d*), the truth does."""
    out = []
    for dwell in DWELLS:
        data = sc.to_dict()
        data["switching"]["dwell"] = dwell
        ss = moments.steady_state(scn.from_dict(data))
        ratio = psi / ss.sup_ms_xtilde if psi is not None and ss.stable and ss.sup_ms_xtilde > 0 else None
        out.append([str(dwell), _g(ss.ms_radius), _g(ss.sup_ms_x), _g(ss.sup_ms_xtilde), _g(ratio, 3)])
    return out


def validation_rows() -> list[list[str]]:
    """Exact against a 10,000-run Monte Carlo of the simulator, example3 and two variants."""
    base = scn.load("example3")
    cases: list[tuple[str, scn.Scenario]] = [("example3", base)]
    data = base.to_dict()
    data["attack"]["dos"] = {"model": "gilbert_elliott", "burst": 4.0}
    cases.append(("example3, Gilbert-Elliott burst 4", scn.from_dict(data)))
    data = base.to_dict()
    data["switching"].update(kind="random", dwell_max=20)
    cases.append(("example3, random dwell 10..20", scn.from_dict(data)))
    rows = []
    for label, sc in cases:
        t = simulate(sc, runs=MC_RUNS)
        sq = bounded_sq(sc, t)
        mc, se = sq.mean(axis=0), sq.std(axis=0, ddof=1) / math.sqrt(MC_RUNS)
        ex = moments.beside_mc(sc, mc, se, quantity="ms_xtilde")
        px = sqnorm(t.x)[:, -1]
        px_band = 1.96 * px.std(ddof=1) / math.sqrt(MC_RUNS)
        within = ex["mc_within_95"]
        assert within is not None  # None only for a run of zero steps
        rows.append([label, _g(ex["ms_xtilde"][-1]), f"{mc[-1]:.4g} ± {1.96 * se[-1]:.2g}",
                     _g(ex["ms_x"][-1]), f"{px.mean():.4g} ± {px_band:.2g}",
                     f"{100 * within:.1f}%"])
    return rows


def speed() -> dict[str, float]:
    sc = scn.load("example3")

    def best(fn: Any, n: int = 5) -> float:
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
        return min(out)

    return {"curve_10000_s": best(lambda: moments.curves(sc, 10_000)),
            "steady_s": best(lambda: moments.steady_state(sc)),
            "mc_1000x300_s": best(lambda: simulate(sc, runs=1000), 2)}


def plot_sweeps(results: dict[str, list[dict[str, Any]]], name: str, path: Path) -> None:
    """psi and the exact steady-state sup E||xtilde||^2 against alpha_bar, beta_bar and gamma (log scale)."""
    from rsw_tools.figures import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6), constrained_layout=True)
    words = {"alpha": "deception probability ᾱ", "beta": "DoS probability β̄", "gamma": "deception bound γ"}
    for ax, (param, rows) in zip(axes, results.items(), strict=True):
        x = [r[param] for r in rows]
        psi = [r["psi"] if r["psi"] else np.nan for r in rows]
        tru = [r["exact_sup_ms_xtilde"] if r["exact_sup_ms_xtilde"] else np.nan for r in rows]
        ax.semilogy(x, psi, "o--", color="#c0392b", label="ψ (Theorem 1)")
        ax.semilogy(x, tru, "s-", color="#1f4e9c", label="exact sup E||x̃||² (steady state)")
        ax.set_xlabel(words[param])
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("mean square")
    axes[0].legend(fontsize=8.5)
    fig.suptitle(f"{name}: Theorem 1's bound ψ against the exact steady-state supremum it bounds", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


DERIVATION = r"""
## The recursion, from eq. (3)

At step k the plant is in mode p = σ(k); the controller holds x̄(k-1) and σ̄(k-1) = q from the last
packet that arrived. Eq. (3) with the paper's channel gives exactly three outcomes, drawn independently
of the state:

| outcome | probability | x̄(k), σ̄(k) | x(k+1) |
| --- | --- | --- | --- |
| DoS drop | b | x̄(k-1), q | A_p x(k) + B_p K_q x̄(k-1) |
| true packet | (1-b)(1-a') | x(k), p | (A_p + B_p K_p) x(k) |
| false packet | (1-b) a' | x_a(k), p | A_p x(k) + B_p K_p x_a(k) |

with b = β̄ and a' = P(deception | delivered): ᾱ for independent attacks (a false packet that is also
dropped is just a drop), ᾱ/(1-β̄) for dependent ones (one uniform split in two disjoint slices). With
z(k) = [x(k); x̄(k-1)] and ẑ = [z; 1], each outcome is ẑ(k+1) = Ā ẑ(k) + G (x_a - m), where m = E[x_a]
enters Ā's last column and x_a - m has zero mean and covariance C, independent of ẑ(k): ball
C = r²/(n+2) I, sphere C = r²/n I, constant C = 0, m = the point (r = γ or γ² by the bound form). So
the second moments per held mode, Z_q(k) = E[ẑ ẑᵀ 1{σ̄(k-1) = q}], obey

    Z_{q'}(k+1) = Σ_{outcomes q → q'} prob · (Ā Z_q(k) Āᵀ + Z_q(k)[mass] · G C Gᵀ),

a linear map (the classical Markov-jump-linear-system moment recursion; ẑ's last entry carries the
masses P(σ̄ = q) and the first moments). E||x(k)||², E||x̃(k)||² = E||x(k)||² + E||x̄(k-1)||² (what ψ
bounds) and E[x(k)] are traces and a column of Σ_q Z_q(k); Z(0) is [x0; x̄0; 1][x0; x̄0; 1]ᵀ on
σ̄(-1) = σ(0), as the simulator starts.

- **Gilbert-Elliott DoS**: b depends on whether the previous packet was dropped, so that bit joins the
  jump state (q, g); g(-1) starts stationary, which is how the simulator draws β(0).
- **Random dwell**: interval lengths uniform on [dwell, dwell_max] and the next mode uniform among the
  others make σ a semi-Markov chain; (mode, age of its interval) joins the jump state, with hazard
  1/(dwell_max - age) once age + 1 ≥ dwell. The operator is then time-invariant.
- **Periodic switching**: σ(k) is known, so the operator of step k is that of mode σ(k); no jump state
  for σ is needed.
- **Refused** (`NotCovered`, exit 2, naming `rsw simulate`): the state and mixed laws (σ depends on x),
  worst_case and adaptive generators (x_a depends on x), replay (x_a is a past state), budgeted DoS
  (depends on the whole attack history).

**Steady state.** Under periodic switching the moments converge (when the loop is mean-square stable)
to a cycle of period T = m · dwell. The one-period map Φ is block triangular (masses → masses; first
moments ← first moments, masses; second moments ← all), so its fixed point is three linear solves: the
stationary masses, then (I - Φ_ff) f = Φ_fm π, then (I - Φ_ss) s = Φ_sf f + Φ_sm π. The spectral radius
of Φ_ss (the "mean-square radius per period") below 1 is exactly mean-square stability; at or above it
there is no steady state and `rsw moments` says so. sup over the cycle of E||x̃(k)||² is what
Theorem 1's ψ bounds; ψ / sup is its conservatism for the scenario's gains.
"""


def build(figures: Path, doc_dir: Path) -> str:
    t0 = time.perf_counter()
    ex3 = scn.load("example3")
    bound = applicable_bound(ex3)
    sweeps = {p: sweep_rows(ex3, p) for p in SWEEPS}
    figures.mkdir(parents=True, exist_ok=True)
    plot_sweeps(sweeps, "example3", figures / "moments-sweep-example3.png")
    from rsw_tools.plots import plot_moments

    res = moments.analyse(ex3)
    plot_moments(res, figures / "moments-example3.png")
    sp = speed()
    rel = os.path.relpath(figures, doc_dir)
    L = ["# Exact mean-square analysis (`rsw moments`)", "",
         f"Generated by `{COMMAND}` (every number below is computed by it; {{secs}} s on the machine that last ran",
         "it). Beyond the paper: under its own assumptions the attacked loop is a Markov jump linear system, so",
         "E[x(k)], E||x(k)||² and E||x̃(k)||² follow a linear recursion and need no Monte Carlo.", "",
         "- `rsw moments SCENARIO [--steps N] [--json] [--plot PNG] [--psi V | --no-psi]`: the exact curves, the",
         "  periodic steady state (solved directly) and ψ beside its supremum.",
         "- `rsw sweep SCENARIO --param alpha|beta|gamma --values ... --exact`: the paper's Tables 1-3 with",
         "  the truth (`exact_sup_ms_xtilde`) and `psi_over_exact` beside ψ and ℓ.",
         "- `rsw simulate`, `rsw mc`, `rsw run --runs` aggregates gain `ms_x_se` and `exact` (the exact curves,",
         "  `mc_within_95`: the fraction of steps where the Monte Carlo mean is within its 95% band of the exact",
         "  value); `rsw stress` gains `exact` per side (tail figures) and dotted exact curves in its plot.",
         "- Code: `rsw_core/moments.py`; tests: `tests/unit/test_moments.py` (large Monte Carlo per covered",
         "  case, a scalar closed form, refusals); speed: `rsw bench --only moments`.",
         DERIVATION,
         "## What it says about the paper's examples", "",
         "Built-in scenarios at their own parameters (ψ as `rsw_core.psi` decides for every study: stated, else",
         "Theorem 1 for the scenario's gains at its design rates):", ""]
    L += _table(["scenario", "switching", "MS radius per period", "sup E‖x‖²", "sup E‖x̃‖²", "ψ", "ψ / sup E‖x̃‖²"],
                scenario_rows())
    L += ["", f"Example 3's ψ = {_g(bound.psi)} is {_g(res.get('psi_over_sup'), 3)} times the true steady-state "
          f"supremum {_g(res['steady_state']['sup_ms_xtilde'])} of E||x̃||². Most of E||x̃||² is the held x̄, i.e. "
          f"the injected x_a itself: the steady-state E||x||² is only {_g(res['steady_state']['sup_ms_x'])}.",
          "Where the table has no ψ (example1: no LMI certificate for its published gains, see REPRODUCTION.md)",
          "the loop can still be mean-square stable (radius per period < 1), and the table gives its true level.", "",
          f"![exact moments of example3]({rel}/moments-example3.png)", "",
          "Example 3 over the paper's sweep parameters (`rsw sweep example3 --param P --values ... --exact`; the",
          "row's value is both the design rate the LMIs use and the attack's own rate):", ""]
    for param, rows in sweeps.items():
        L += [f"**{param}**", ""]
        L += _table([param, "ψ", "ℓ", "exact sup E‖x̃‖²", "ψ / exact"],
                    [[_g(r[param]), _g(r["psi"]), _g(r["ell"]), _g(r["exact_sup_ms_xtilde"]),
                      _g(r["psi_over_exact"], 3)] for r in rows])
        L.append("")
    ratios = [r["psi_over_exact"] for rows in sweeps.values() for r in rows if r["psi_over_exact"]]
    def trend(param: str) -> str:
        rs = [(r[param], r["psi_over_exact"]) for r in sweeps[param] if r["psi_over_exact"]]
        return f"{rs[0][1]:.3g} at {param} = {rs[0][0]:g} to {rs[-1][1]:.3g} at {rs[-1][0]:g}"

    L += [f"Across these {len(ratios)} points ψ overstates the truth by a factor {min(ratios):.3g} to "
          f"{max(ratios):.3g}: the bound is nowhere tight for these gains. The factor runs from {trend('alpha')}, "
          f"from {trend('beta')}, and from {trend('gamma')} (γ scales ψ and the truth alike, by x_a's second "
          "moment). At ᾱ = 0 nothing is injected and the truth is 0 while ψ is a solver-level number.", "",
          f"![psi against the truth]({rel}/moments-sweep-example3.png)", "",
          "ψ does not depend on the dwell time (once dwell ≥ τ_d*); the truth does:", ""]
    L += _table(["dwell", "MS radius per period", "sup E‖x‖²", "sup E‖x̃‖²", "ψ / sup E‖x̃‖²"],
                dwell_rows(ex3, bound.psi))
    L += ["", "## Exact against Monte Carlo", "",
          f"The simulator's mean over {MC_RUNS} runs (seed 1, 300 steps) beside the exact value at k = N "
          "(± 1.96 standard errors), and the fraction of steps k = 1..N at which the Monte Carlo mean is within "
          "its 95% band of the exact curve:", ""]
    L += _table(["case", "exact E‖x̃(N)‖²", "MC E‖x̃(N)‖²", "exact E‖x(N)‖²", "MC E‖x(N)‖²", "MC within 95%"],
                validation_rows())
    L += ["", "## Speed", "",
          f"Measured by this generator (best of 5): 10,000 exact steps of example3 in "
          f"{1000 * sp['curve_10000_s']:.1f} ms, its periodic steady state in {1000 * sp['steady_s']:.2f} ms "
          f"(both including building the jump system); for scale, 1,000 simulator runs of its 300 steps take "
          f"{sp['mc_1000x300_s']:.2f} s (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cpus while "
          "measuring: compare the ratio, not the absolute times). `rsw bench --only moments` measures the same "
          "and the random-dwell and Gilbert-Elliott variants.", ""]
    text = "\n".join(L) + "\n"
    return text.replace("{secs}", f"{time.perf_counter() - t0:.0f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rsw_tools.moments_doc", description=__doc__.splitlines()[0])
    root = Path(os.environ.get("RSW_ROOT", Path.cwd()))
    p.add_argument("--out-doc", default=str(root / "docs" / "MOMENTS.md"))
    p.add_argument("--figures", default=str(root / "docs" / "figures"))
    args = p.parse_args(argv)
    doc = Path(args.out_doc)
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(build(Path(args.figures), doc.parent))
    print(doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
