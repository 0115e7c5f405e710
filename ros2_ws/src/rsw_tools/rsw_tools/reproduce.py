"""Regenerate docs/REPRODUCTION.md: every number the paper publishes in Examples 1-3 and Tables 1-3,
beside the value rsw_core.lmi computes for it (live, at generation time), with the explanation of
each difference that we can defend.

    scripts/rsw-reproduce                 # writes docs/REPRODUCTION.md and the findings blocks of
                                          # README.md and docs/FINDINGS.md (steps > 2 s say "working on")
    scripts/rsw-reproduce --out FILE.md   # the report somewhere else (blocks untouched unless --root)
    scripts/rsw-reproduce --bench [--json]  # LMI timings (compile and solve separately)

The paper's published values are copied below as data (PAPER_*), each with the place it comes from.
Nothing computed is hard-coded, and nothing is tuned to make a number agree. No rclpy here.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np

from rsw_core import bounds, lmi, scenario
from rsw_core.scenario import Scenario
from rsw_tools import verdicts
from rsw_tools.verdicts import working

COMMAND = "scripts/rsw-reproduce"
DEFAULT_OUT = Path("docs") / "REPRODUCTION.md"

# ------------------------------------------------------------------ the paper's published values
# Copied by hand from ../shared/paper/resilient_switched_control.tex, beside the checkout (section "Numerical
# examples", Examples 1-3 and Tables 1-3). These are the paper's numbers, not ours; the report
# compares against them. tests/unit/test_reproduce.py re-parses the .tex and checks this copy.

# Example 1 (tex "subsection{Example 1}"): rho_s = 0.15, rho_u = 0.3, gamma = alpha = beta = 0.13,
# mu = 1.1; "By Theorem 2, the controller gains can be calculated as K_1, K_2 with epsilon = 1.7389,
# tau_d* = 8.1838". A, B are in the built-in scenario example1 (checked against the tex by the test).
PAPER_EX1: dict[str, Any] = {
    "K": [[[0.7848, 0.0864], [0.2825, 0.3376]], [[-1.6734, 1.9332], [0.0410, 0.1545]]],
    "eps": 1.7389, "tau_d_star": 8.1838,
    "rho_s": 0.15, "rho_u": 0.3, "mu": 1.1, "alpha": 0.13, "beta": 0.13, "gamma": 0.13,
}

# Example 2 (tex "subsection{Example 2}"): Theorem 3, rho_s = 0.1, lambda = 1, mu = 1.05,
# mu_1 = 1.1, mu_2 = 1.7 and the controller gains K_1, K_2. The paper states no attack rates, no
# deception bound and no x0 for Example 2: alpha = beta = gamma = 0.13 and x0 = [1, -1] are rsw's
# assumption (the values of Examples 1 and 3), flagged in the report.
PAPER_EX2: dict[str, Any] = {
    "A": [[[-0.35, 0.70], [0.92, 0.56]], [[0.96, 0.33], [0.36, -0.34]]],
    "B": [[[0.48, 0.51], [-0.79, 0.06]], [[-0.50, -0.96], [0.72, 0.51]]],
    "K": [[[0.9854, 0.2560], [0.5152, -2.4460]], [[-1.6440, 1.9572], [1.6131, -0.8412]]],
    "rho_s": 0.1, "lam": 1.0, "mu": 1.05, "mu1": 1.1, "mu2": 1.7,
}

# Example 3 (tex "subsection{Example 3}"), time-dependent case: rho_s = 0.1, rho_u = 0.4,
# gamma = alpha = beta = 0.13, mu = 1.1; "By Theorem 2 ... K_1, K_2 with epsilon = 0.0037,
# tau_d* = 7.9036". Mixed-switching case: rho_s = 0.1, lambda = 1, mu = 2, mu_1 = 1.1, mu_2 = 1.7 and
# gains K_1 = [-41.4486 -51.4499], K_2 = [-34.6328 -32.7794]. A, B are the built-in example3.
PAPER_EX3: dict[str, Any] = {
    "K": [[[-2.4502, -1.3115]], [[-4.3778, -2.5042]]],
    "eps": 0.0037, "tau_d_star": 7.9036,
    "rho_s": 0.1, "rho_u": 0.4, "mu": 1.1, "alpha": 0.13, "beta": 0.13, "gamma": 0.13,
}
PAPER_EX3_MIXED: dict[str, Any] = {
    "K": [[[-41.4486, -51.4499]], [[-34.6328, -32.7794]]],
    "rho_s": 0.1, "lam": 1.0, "mu": 2.0, "mu1": 1.1, "mu2": 1.7,
}

# Tables 1-3 (tex labels Tab_alpha, Tab_beta, Tab_level), in the Example 1 section. The tex has
# stray spaces inside some numbers ("0. 3042", "0. 8052"); they are read as 0.3042, 0.8052.
PAPER_TABLES: dict[str, dict[str, Any]] = {
    "alpha": {  # Table 1: psi and ell with different deception attack probabilities
        "label": "Tab_alpha", "title": "Table 1 (deception probability alpha_bar)",
        "values": [0.0, 0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22],
        "psi": [0.2262, 0.2319, 0.2388, 0.2471, 0.2564, 0.2669, 0.2783, 0.2908, 0.3042, 0.3188, 0.3348, 0.3526],
        "ell": [0.8506, 0.8469, 0.8428, 0.8383, 0.8335, 0.8284, 0.8230, 0.8173, 0.8114, 0.8052, 0.7987, 0.7918],
    },
    "beta": {  # Table 2: psi and ell with different DoS attack probabilities
        "label": "Tab_beta", "title": "Table 2 (DoS probability beta_bar)",
        "values": [0.0, 0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22],
        "psi": [0.2540, 0.2560, 0.2582, 0.2607, 0.2636, 0.2669, 0.2708, 0.2754, 0.2813, 0.2892, 0.3008, 0.3214],
        "ell": [0.8309, 0.8306, 0.8303, 0.8297, 0.8292, 0.8284, 0.8270, 0.8249, 0.8216, 0.8264, 0.8084, 0.7953],
    },
    "gamma": {  # Table 3: psi and ell with different deception attack levels
        "label": "Tab_level", "title": "Table 3 (deception bound gamma_bar)",
        "values": [0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22, 0.24],
        "psi": [0.0107, 0.0427, 0.0961, 0.1708, 0.2669, 0.3843, 0.5231, 0.6832, 0.8647, 1.0676, 1.2917, 1.5373],
        "ell": [0.8284, 0.8284, 0.8284, 0.8284, 0.8284, 0.8284, 0.8284, 0.8284, 0.8647, 1.0676, 1.2917, 1.5373],
    },
}

# Example 1 text: "it is found that the system can be stabilizable yet the LMIs become infeasible
# when beta_bar = 0.4 and other parameters are chosen unchanged".
PAPER_BETA_CLAIM = 0.4


# ------------------------------------------------------------------ scenarios


_with = verdicts.with_attack


def example2() -> Scenario:
    """Example 2 of the paper as a scenario (attack rates, gamma and x0 are rsw's assumptions)."""
    return scenario.from_dict({
        "name": "example2",
        "description": "Example 2 of the paper (Theorem 3, mixed switching): A, B, K as published. The paper "
                       "states no attack rates, deception bound or x0; 0.13 / 0.13 / 0.13 and x0 = [1, -1] "
                       "are rsw's assumptions (the values of Examples 1 and 3).",
        "sample_time": 1.0,
        "system": {"A": PAPER_EX2["A"], "B": PAPER_EX2["B"]},
        "controller": {"K": PAPER_EX2["K"]},
        "attack": {"alpha_bar": 0.13, "beta_bar": 0.13, "gamma": 0.13},
        "switching": {"law": "time", "kind": "periodic", "dwell": 10, "initial_mode": 1},
        "design": {"rho_s": PAPER_EX2["rho_s"]},
        "x0": [1.0, -1.0],
        "steps": 200,
        "seed": 1,
    })


# ------------------------------------------------------------------ formatting


def _f(v: Any, d: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return str(v)
        if v == 0.0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.{d - 1}e}"
        if abs(v) >= 1:
            return f"{v:.{d}g}"
        return f"{v:.{d}f}"
    return str(v)


def _K(K: Sequence[Any] | None) -> str:
    if K is None:
        return "—"
    parts = []
    for p, k in enumerate(K):
        rows = "; ".join(" ".join(f"{x:.4f}" for x in row) for row in np.atleast_2d(np.asarray(k, float)))
        parts.append(f"K{p + 1} = [{rows}]")
    return ", ".join(parts)


def _cap(text: str) -> str:
    """First letter upper case, the rest as is (str.capitalize would lower-case names like conn2_Ap)."""
    return text[:1].upper() + text[1:]


def _rho(rs: Sequence[float]) -> str:
    return ", ".join(f"{r:.4f}" + ("" if r < 1 else " (NOT Schur)") for r in rs)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return out


_status = verdicts.status


def _versions() -> str:
    import clarabel
    import scs

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{platform.system()} {platform.release()} {platform.machine()}, {cpu}, {os.cpu_count()} CPUs; "
            f"Python {platform.python_version()}, numpy {np.__version__}, cvxpy {cp.__version__}, "
            f"Clarabel {getattr(clarabel, '__version__', '?')}, SCS {getattr(scs, '__version__', '?')}; "
            f"solver Clarabel (SCS fallback), certificate tolerance {lmi.TOL:g} relative")


def _solve_rho_u(target: float, mu: float, beta: float, rho_s: float) -> float | None:
    """rho_u with tau_d*(mu, beta, rho_s, rho_u) = target (bisection; None if out of reach)."""
    hi = (1.0 - rho_s) / beta - 1.0 - 1e-9  # c < 1
    lo = 1e-9
    f = lambda ru: bounds.tau_d_star(mu, beta, rho_s, ru) - target  # noqa: E731
    if hi <= lo or f(lo) > 0 or f(hi) < 0:
        return None
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return (lo + hi) / 2


# ------------------------------------------------------------------ the report


def _table_rows(sc: Scenario, param: str, values: Sequence[float],
                compiled: dict[str, lmi.LMIProblem]) -> list[dict[str, Any]]:
    """Per table point: Theorem 1 on the scenario's gains (ψ, ℓ), and ψ of Theorem 2's own synthesis LMIs
    (ε and block-diagonal P of the synthesis, as the paper's tables) in each form. γ̄ enters no LMI, so a γ̄
    column reuses the base point's synthesis and rescales."""
    rows = lmi.sweep(sc, param, values, theorem=1)
    a0, b0 = sc.design_rates
    cache: dict[str, lmi.Result] = {}
    for row in rows:
        a, b, g = a0, b0, sc.attack.bound
        if param == "alpha":
            a = row[param]
        elif param == "beta":
            b = row[param]
        else:
            g = row[param]
        for form, prob in compiled.items():
            if param == "gamma" and form in cache:
                r = cache[form]
            else:
                r = lmi.theorem2(sc, alpha=a, beta=b, form=form, recheck=False, compiled=prob, diagnose=False)
                if param == "gamma":
                    cache[form] = r
            row[f"t2_{form}"] = verdicts.psi_of_synthesis(r, sc, b, g)
    return rows


def build_report() -> tuple[str, dict[str, Any]]:
    """Compute everything and return (markdown, summary dict)."""
    t_start = time.perf_counter()
    ex1, ex3 = scenario.load("example1"), scenario.load("example3")
    ex2 = example2()
    ex3m = _with(ex3, K=PAPER_EX3_MIXED["K"])
    summary: dict[str, Any] = {}
    find: list[list[str]] = []  # rows of the findings table: item, paper, ours, explanation
    L: list[str] = []

    # ---------------- Example 1
    t = working("Example 1 (Theorem 1 under each reading of K, Theorem 2 in both forms)")
    e1_rho = lmi.spectral_radii(ex1.A, ex1.B, ex1.K)
    e1_t1 = lmi.theorem1(ex1)
    e1_t2 = lmi.theorem2(ex1)
    e1_t2p = lmi.theorem2(ex1, form="printed")
    e1_read = verdicts.example1_readings(ex1)
    summary["example1_readings"] = {tr.label: {"radii": tr.radii, "thm1": tr.result.feasible}
                                    for tr in e1_read.trials}
    p1 = PAPER_EX1
    e1_tau = bounds.tau_d_star(p1["mu"], p1["beta"], p1["rho_s"], p1["rho_u"])
    e1_ru = {rs: _solve_rho_u(p1["tau_d_star"], p1["mu"], p1["beta"], rs) for rs in (0.15, 0.1)}
    summary["example1"] = {"rho": e1_rho, "thm1": e1_t1.feasible, "thm2": e1_t2.feasible,
                           "thm2_printed": e1_t2p.feasible, "tau_d_star": e1_tau}
    find.append(["Ex. 1: A_p + B_p K_p Schur (Theorem 1 premise)", "Schur (implied)", _rho(e1_rho),
                 "**gains not Schur**: mode 2 of the published K has spectral radius > 1"])
    find.append(["Ex. 1: Theorem 1 on published K", "feasible (implied)", _status(e1_t1),
                 f"**{verdicts.verdict_word(e1_t1)}**" + (", consistent with the non-Schur mode 2"
                                                          if not e1_t1.feasible and max(e1_rho) >= 1 else "")])
    find.append(["Ex. 1: Theorem 1 under each reading of K tried", "—",
                 "; ".join(f"{tr.label}: {verdicts.verdict_word(tr.result)}" for tr in e1_read.trials),
                 e1_read.sentence() + ". Spectral radii: " + verdicts.schur_sentence(e1_read)])
    both_inf = not e1_t2.feasible and not e1_t2p.feasible
    find.append(["Ex. 1: Theorem 2 synthesis (K, ε)", f"{_K(p1['K'])}, ε = {p1['eps']}",
                 f"derived: {_status(e1_t2)}; printed: {_status(e1_t2p)}",
                 ("**infeasible in both forms** at the stated ρ_s, ρ_u, μ: the gains cannot have come from these "
                  "LMIs with these parameters (typo in parameters or in K: unknown which)") if both_inf else
                 f"derived {verdicts.verdict_word(e1_t2)}, printed {verdicts.verdict_word(e1_t2p)}"])
    find.append(["Ex. 1: τ_d*", f"{p1['tau_d_star']}", f"{e1_tau:.4f} (eq. taud, stated parameters)",
                 "**derivation**: τ_d* depends only on (μ, β̄, ρ_s, ρ_u); the same formula reproduces Ex. 3's 7.9036, "
                 "so the paper's Ex. 1 value used other parameters" +
                 (f" (ρ_s = 0.1, ρ_u = {e1_ru[0.1]:.4f} would give it — a hypothesis, not a claim)"
                  if e1_ru[0.1] is not None else "")])

    L += ["## Example 1 (Theorem 2, time-dependent switching)", "",
          f"Scenario `example1` (A, B, K as published); ρ_s = {p1['rho_s']}, ρ_u = {p1['rho_u']}, μ = {p1['mu']}, "
          f"ᾱ = β̄ = γ̄ = {p1['alpha']}.", ""]
    L += _table(["quantity", "paper", "ours (live)", "explanation"], [
        ["K_p", _K(p1["K"]), _K(e1_t2.K) if e1_t2.K is not None else "no gain: Theorem 2 infeasible",
         f"Theorem 2 {verdicts.verdict_word(e1_t2)} (derived), {verdicts.verdict_word(e1_t2p)} (printed) at the "
         "stated parameters"],
        ["ρ(A_p + B_p K_p) of the published K", "< 1 (Theorem 1 premise)", _rho(e1_rho), "gains not Schur"],
        ["Theorem 1 on the published K", "feasible (implied)", _status(e1_t1), verdicts.verdict_word(e1_t1)],
        ["Theorem 2 synthesis, derived form", "feasible", _status(e1_t2), verdicts.verdict_word(e1_t2)],
        ["Theorem 2 synthesis, printed form", "feasible", _status(e1_t2p), verdicts.verdict_word(e1_t2p)],
        ["ε", p1["eps"], _f(e1_t2.eps) if e1_t2.feasible else "— (infeasible)",
         "not comparable even if feasible: ε scales with P (normalisation unknown)"],
        ["τ_d*", p1["tau_d_star"], f"{e1_tau:.4f}", "derivation (see findings)"],
    ])
    notes1 = [n for n in e1_t1.notes] + [f"Theorem 2: {n}" for n in e1_t2.notes]
    if e1_t2.synthesis is not None:
        notes1 += [f"Theorem 2 synthesis: {n}" for n in e1_t2.synthesis.notes if n not in e1_t2.notes]
    L += ["", "Solver diagnostics:", ""] + [f"* {n}" for n in notes1]
    L += ["", "Theorem 1 (derived form) under each reading of the published K tried:", ""]
    L += _table(["reading", "ρ(A_p + B_p K_p)", "Theorem 1"],
                [[tr.label, _rho(tr.radii), tr.cell()] for tr in e1_read.trials])
    L += ["", f"{e1_read.sentence()}."]
    print(f"  Example 1 done in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    L += ["", "τ_d* by eq. (taud), τ_d* = −ln μ̄ / ln(1−ρ_s), μ̄ = μ(2−β̄−c)/(1−c), c = β̄(1+ρ_u)/(1−ρ_s), at the "
          f"stated parameters: **{e1_tau:.4f}** (paper: {p1['tau_d_star']}). Solving for the ρ_u that would give "
          f"{p1['tau_d_star']}: with ρ_s = 0.15 → {_f(e1_ru[0.15])}, with ρ_s = 0.1 (Ex. 3's) → "
          f"{_f(e1_ru[0.1])}. Reported only as a possible explanation; no parameter is changed anywhere "
          "else in this report.", ""]

    # ---------------- Example 2
    p2 = PAPER_EX2
    e2_rho = lmi.spectral_radii(ex2.A, ex2.B, ex2.K)
    e2_t3 = lmi.theorem3(ex2, lam=p2["lam"], mu=p2["mu"], mu1=p2["mu1"], mu2=p2["mu2"])
    t = working("Example 2 under Theorem 1")
    e2_t1 = verdicts.example2_theorem1(ex2, mu=p2["mu"])
    print(f"  Example 2 done in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    summary["example2"] = {"rho": e2_rho, "thm3": e2_t3.feasible, **{k: v for k, v in e2_t3.figures.items()
                                                                      if v is not None}}
    t3fig = e2_t3.figures
    find.append(["Ex. 2: ρ(A_p + B_p K_p) of the published K", "not stated (Theorem 3 does not require Schur)",
                 _rho(e2_rho), "—"])
    find.append(["Ex. 2: Theorem 3 (λ=1, μ=1.05, μ1=1.1, μ2=1.7)", "feasible (implied)", _status(e2_t3),
                 ("matches (feasible)" if e2_t3.feasible else "**infeasible**")
                 + "; attack rates are **not stated** for Ex. 2 — ours assume ᾱ = β̄ = 0.13"])
    summary["example2"]["thm1"] = {tr.label: tr.result.feasible for tr in e2_t1.trials}
    find.append(["Ex. 2: Theorem 1 on the published K (time law)", "— (the paper uses Theorem 3 here)",
                 "; ".join(f"{tr.label}: {verdicts.verdict_word(tr.result)}" for tr in e2_t1.trials),
                 e2_t1.sentence() + "; Example 2 states no ρ_u, so these values are tried"])
    L += ["## Example 2 (Theorem 3, mixed switching)", "",
          "Built in `reproduce.py` from the paper's A_p, B_p, K_p (`example2()`); ρ_s = 0.1, λ = 1, μ = 1.05, "
          "μ1 = 1.1, μ2 = 1.7. The paper gives no attack rates for Example 2: ᾱ = β̄ = 0.13 are assumed.", ""]
    L += _table(["quantity", "paper", "ours (live)", "explanation"], [
        ["K_p", _K(p2["K"]), "(checked, not designed: Theorem 3 takes K as given)", "—"],
        ["ρ(A_p + B_p K_p)", "not stated", _rho(e2_rho), "—"],
        ["Theorem 3 LMIs (thm4_1)-(thm4_5)", "feasible (implied)", _status(e2_t3), "assumed attack rates"],
        ["ε", "not stated", _f(e2_t3.eps) if e2_t3.feasible else "—", "normalisation Q_p ⪰ I, P_p ≻ 0"],
        ["τ_d1* = max(−ln μ1, −ln μ2)/ln(1−ρ_s)", "not stated", _f(t3fig.get("tau_d1_star")), "formula"],
        ["τ_d2* = ln μ / ln(1+λ) (upper bound on τ_d2)", "not stated", _f(t3fig.get("tau_d2_star")), "formula"],
    ])
    if e2_t3.notes:
        L += [""] + [f"* {n}" for n in e2_t3.notes]
    L += ["", "The same gains under the time law (Theorem 1, derived form; docs/BEYOND.md runs this case):", ""]
    L += _table(["parameters", "Theorem 1", "diagnosis"],
                [[f"{tr.label}, μ = {tr.params['mu']:g}, ρ_s = {ex2.design.rho_s:g}", tr.cell(),
                  "; ".join(tr.result.notes[-2:])] for tr in e2_t1.trials])
    L += ["", f"{e2_t1.sentence()}.", ""]

    # ---------------- Example 3, time-dependent
    t = working("Example 3 (Theorem 1, Theorem 2 in both forms and each reading of the printed form)")
    p3 = PAPER_EX3
    e3_rho = lmi.spectral_radii(ex3.A, ex3.B, ex3.K)
    e3_t1 = lmi.theorem1(ex3)
    e3_t2 = lmi.theorem2(ex3)
    e3_t2p = lmi.theorem2(ex3, form="printed")
    readings = verdicts.printed_readings(ex3, p3["K"], known={lmi.PRINTED_T2_FIXES: e3_t2p})
    print(f"  Example 3 done in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    e3_tau = bounds.tau_d_star(p3["mu"], p3["beta"], p3["rho_s"], p3["rho_u"])
    Kp3 = np.asarray(p3["K"], float)

    def rho_of(r: lmi.Result) -> str:
        return _rho(lmi.spectral_radii(ex3.A, ex3.B, np.stack(r.K))) if r.K is not None else "—"

    def dist(r: lmi.Result) -> float | None:
        return None if r.K is None else float(np.max(np.abs(np.stack(r.K) - Kp3)))

    def inv(r: lmi.Result) -> str:
        if not r.feasible or r.P is None or r.eps is None:
            return "—"
        return _f(r.eps / min(float(np.linalg.eigvalsh(p).min()) for p in r.P))

    def syn_eps(r: lmi.Result) -> str:
        return _f(r.synthesis.eps) if r.synthesis is not None and r.synthesis.feasible else "—"

    d_der, d_pri = dist(e3_t2), dist(e3_t2p)
    summary["example3"] = {"rho": e3_rho, "thm1": e3_t1.feasible, "thm1_eps": e3_t1.eps,
                           "thm1_tau": e3_t1.figures.get("tau_d_star"), "thm2": e3_t2.feasible,
                           "thm2_K": None if e3_t2.K is None else [np.asarray(k).tolist() for k in e3_t2.K],
                           "thm2_eps": e3_t2.eps, "thm2_printed": e3_t2p.feasible,
                           "thm2_printed_K": None if e3_t2p.K is None else [np.asarray(k).tolist() for k in e3_t2p.K],
                           "thm2_printed_dist": d_pri, "thm2_derived_dist": d_der,
                           "readings": {"+".join(r.fixes) or "literal": r.dist for r in readings}}
    find.append(["Ex. 3: ρ(A_p + B_p K_p) of the published K", "Schur (implied)", _rho(e3_rho),
                 "matches (Schur)" if max(e3_rho) < 1 else "gains not Schur"])
    find.append(["Ex. 3: Theorem 1 on the published K", "feasible (implied)", _status(e3_t1),
                 "matches" if e3_t1.feasible else "infeasible"])
    if d_pri is not None and d_der is not None:
        gap_expl = (f"the **printed form reproduces the published gains** to {d_pri:.4f} (max |ΔK| over entries); our "
                    f"derived form is {d_der:.3f} away. So the difference is our reformulation (three exact outcome "
                    "rows instead of the paper's five Θ rows, which bound a different expectation), not an unstated "
                    "objective or normalisation: both forms use P_p ⪰ I and min ε") if d_pri < d_der else (
                    f"printed form {d_pri:.4f} from the published gains, derived {d_der:.4f}")
    else:
        gap_expl = "Theorem 2 infeasible in one form: " + f"derived {_status(e3_t2)}, printed {_status(e3_t2p)}"
    find.append(["Ex. 3: Theorem 2 gains K_p", _K(p3["K"]),
                 f"printed form: {_K(e3_t2p.K)}; derived form: {_K(e3_t2.K)}", gap_expl])
    find.append(["Ex. 3: which reading of the printed Theorem 2", "—",
                 "; ".join(f"{'+'.join(r.fixes) or 'literal'}: " + ("—" if r.dist is None else f"{r.dist:.4f}")
                           for r in readings),
                 verdicts.closest_reading_sentence(readings) + "; the printed form (`--form printed`) is that reading"])
    find.append(["Ex. 3: ε", str(p3["eps"]),
                 f"{_f(e3_t1.eps)} (Thm 1, published K); synthesis LMIs: {syn_eps(e3_t2p)} (printed), "
                 f"{syn_eps(e3_t2)} (derived)",
                 "**unknown normalisation of P/ε**: the LMIs are homogeneous in (P, ε), so ε alone is arbitrary; "
                 f"the scale-free ε/min λ_min(P) is {inv(e3_t1)} (Thm 1) — the paper gives no P to compare"])
    find.append(["Ex. 3: τ_d*", str(p3["tau_d_star"]), f"{e3_tau:.4f}",
                 "matches" if abs(e3_tau - p3["tau_d_star"]) < 5e-5 else "differs"])
    psi_pub, psi_pri, psi_der = (r.figures.get("psi") for r in (e3_t1, e3_t2p, e3_t2))
    if None not in (psi_pub, psi_pri, psi_der) and d_pri is not None:
        order = sorted((("published", psi_pub), ("printed-form", psi_pri), ("derived-form", psi_der)),
                       key=lambda kv: float(kv[1] or 0.0))
        builtin = (f"`example3` carries the **published gains**: the printed form reproduces them to {d_pri:.4f}, so "
                   "they are the paper's Theorem 2 (printed form) design to the printed digits, and they pass the "
                   f"exact Theorem 1 (derived form) with ψ = {_f(psi_pub, 5)}. By that exact ψ the gains rank "
                   + " < ".join(f"{k} {_f(v, 5)}" for k, v in order)
                   + "; the derived-form gains are ours, not the paper's, and `rsw design example3 --theorem 2 "
                   "[--form printed] --write` produces either")
    else:
        builtin = "`example3` carries the published gains (a Theorem 2 form is infeasible here; see the table)"
    summary["example3"]["builtin"] = builtin
    find.append(["Ex. 3: gains of the built-in `example3`", "—", "published K", builtin])
    L += ["## Example 3, time-dependent switching (Theorems 1 and 2)", "",
          f"Scenario `example3` (aero-engine model, A, B, K as published); ρ_s = {p3['rho_s']}, ρ_u = {p3['rho_u']}, "
          f"μ = {p3['mu']}, ᾱ = β̄ = γ̄ = {p3['alpha']}; ℓ uses rsw's x0 = [1, −1], x̄0 = 0, initial mode 1 "
          "(the paper states no x0). Both Theorem 2 forms: P¹_p, P²_p ⪰ I, minimise ε; the figures (ε, ψ, ℓ) of a "
          "synthesised K come from its Theorem 1 re-check (derived form, full P).", ""]
    L += _table(["quantity", "paper", "ours: Thm 1 on the published K", "ours: Thm 2, printed form",
                 "ours: Thm 2, derived form", "explanation"], [
        ["K_p", _K(p3["K"]), "(given)", _K(e3_t2p.K), _K(e3_t2.K), "see findings: the printed form reproduces them"],
        ["max |K − K_paper|", "0", "0", _f(d_pri), _f(d_der), "—"],
        ["ρ(A_p + B_p K_p)", "< 1 (premise)", _rho(e3_rho), rho_of(e3_t2p), rho_of(e3_t2), "—"],
        ["LMIs", "feasible", _status(e3_t1), _status(e3_t2p), _status(e3_t2), "—"],
        ["ε of the synthesis LMIs", p3["eps"], "—", syn_eps(e3_t2p), syn_eps(e3_t2),
         "normalisation of P/ε (ours P_p ⪰ I, min ε)"],
        ["ε (Theorem 1 re-check)", "—", _f(e3_t1.eps), _f(e3_t2p.eps), _f(e3_t2.eps), "—"],
        ["ε / min_p λ_min(P_p) (scale-free)", "not stated", inv(e3_t1), inv(e3_t2p), inv(e3_t2), "—"],
        ["τ_d*", p3["tau_d_star"], _f(e3_t1.figures.get("tau_d_star"), 5), _f(e3_t2p.figures.get("tau_d_star"), 5),
         _f(e3_t2.figures.get("tau_d_star"), 5), "formula"],
        ["ψ", "plotted only (Fig. Fig_norm1)", _f(psi_pub), _f(psi_pri), _f(psi_der), "—"],
        ["ℓ", "not stated", _f(e3_t1.figures.get("ell")), _f(e3_t2p.figures.get("ell")),
         _f(e3_t2.figures.get("ell")), "depends on x0 (unknown)"],
    ])
    L += ["", "Readings of the printed Theorem 2 (each a set of typo fixes that a proof step shows; see "
          "docs/DESIGN_NOTES.md): the gains each gives against the published ones.", ""]
    L += _table(["fixes applied", "K_p", "max |K − K_paper|", "synthesis ε"],
                [["none (fully literal)" if not r.fixes else " + ".join(r.fixes), _K(r.result.K), _f(r.dist),
                  syn_eps(r.result)] for r in readings])
    L += ["", f"Verdict: {verdicts.closest_reading_sentence(readings)}. `--form printed` applies "
          f"{' + '.join(lmi.PRINTED_T2_FIXES)} only.", "", f"Built-in gains: {builtin}.", ""]

    # ---------------- Example 3, mixed switching
    pm = PAPER_EX3_MIXED
    e3m_rho = lmi.spectral_radii(ex3m.A, ex3m.B, ex3m.K)
    e3m_t3 = lmi.theorem3(ex3m, lam=pm["lam"], mu=pm["mu"], mu1=pm["mu1"], mu2=pm["mu2"])
    e3m_swap = lmi.theorem3(ex3m, lam=pm["lam"], mu=pm["mu2"], mu1=pm["mu1"], mu2=pm["mu"])
    summary["example3_mixed"] = {"rho": e3m_rho, "thm3": e3m_t3.feasible, "thm3_swapped_mu_mu2": e3m_swap.feasible}
    find.append(["Ex. 3 mixed: ρ(A_p + B_p K_p) of the published K", "not stated", _rho(e3m_rho),
                 "gains not Schur" if max(e3m_rho) >= 1 else "Schur"])
    slack = 1 + pm["lam"] - pm["lam"] * pm["mu"]
    find.append(["Ex. 3 mixed: Theorem 3 (λ=1, μ=2, μ1=1.1, μ2=1.7)", "feasible (implied)", _status(e3m_t3),
                 "**infeasible by derivation**, twice: (thm4_4) μQ_p ⪯ P_q and (thm4_5) P_q ⪯ μ2 Q_p need μ ≤ μ2 "
                 "(Q_p ≻ 0), but μ = 2 > μ2 = 1.7 (typo?); and, for any K, summing (thm4_3) over the two modes gives "
                 f"Σ_p A_pᵀQ_pA_p ⪯ (1+λ−λμ) Σ_p Q_p = {slack:g}·Σ_p Q_p, impossible with Q_p ≻ 0 and A_p nonsingular "
                 "when 1+λ−λμ ≤ 0" + (" (here it is)" if slack <= 0 else " (not the case here)")])
    L += ["## Example 3, mixed switching (Theorem 3)", "",
          f"Example 3's A, B with the published mixed-switching gains; ρ_s = {pm['rho_s']}, λ = {pm['lam']}, "
          f"μ = {pm['mu']}, μ1 = {pm['mu1']}, μ2 = {pm['mu2']}, ᾱ = β̄ = 0.13.", ""]
    L += _table(["quantity", "paper", "ours (live)", "explanation"], [
        ["K_p", _K(pm["K"]), "(checked, not designed)", "—"],
        ["ρ(A_p + B_p K_p)", "not stated", _rho(e3m_rho), "Theorem 3 does not require Schur gains"],
        ["Theorem 3 LMIs as published", "feasible (implied)", _status(e3m_t3), "μ2 < μ: infeasible by derivation"],
        ["diagnostic only: μ and μ2 swapped (μ = 1.7, μ2 = 2)", "—", _status(e3m_swap),
         "tests the swap hypothesis only (not used elsewhere)" +
         ("" if e3m_swap.feasible else "; " + "; ".join(e3m_swap.notes))],
    ])
    L += [""] + [f"* {n}" for n in e3m_t3.notes] + [""]

    # ---------------- Tables 1-3
    T = PAPER_TABLES
    base_cols = {k: T[k]["values"].index(0.10) for k in T}
    base = {k: (T[k]["psi"][i], T[k]["ell"][i]) for k, i in base_cols.items()}
    same = len(set(base.values())) == 1
    g = np.asarray(T["gamma"]["values"])
    ratio = np.asarray(T["gamma"]["psi"]) / g**2
    floor = T["gamma"]["ell"][0]
    ell_rule = all(abs(e - max(floor, s)) < 1e-4 for s, e in zip(T["gamma"]["psi"], T["gamma"]["ell"], strict=True))
    base_a = base_b = base_g = 0.10
    mb_base = bounds.mu_bar(p1["mu"], base_b, p1["rho_s"], p1["rho_u"])
    x0_bound = math.sqrt(base["alpha"][1] / mb_base)
    ell_b = T["beta"]["ell"]
    nonmono = [T["beta"]["values"][i] for i in range(1, len(ell_b) - 1)
               if ell_b[i] > ell_b[i - 1] and ell_b[i] > ell_b[i + 1]]
    ex1b, ex3b = _with(ex1, alpha_bar=base_a, beta_bar=base_b, gamma=base_g), \
        _with(ex3, alpha_bar=base_a, beta_bar=base_b, gamma=base_g)
    tab_rows = {}
    t = working("Tables 1-3 (Theorem 1, Theorem 2 in both forms, 36 points on two systems)")
    comp = {name: {form: lmi.theorem2_problem(sc.A, sc.B, float(sc.design.rho_s or 0.0), float(sc.design.rho_u or 0.0),
                                              float(sc.design.mu or 1.0), form) for form in lmi.FORMS}
            for name, sc in (("ex1", ex1b), ("ex3", ex3b))}
    for key in ("alpha", "beta", "gamma"):
        tab_rows[key] = {"ex1": _table_rows(ex1b, key, T[key]["values"], comp["ex1"]),
                         "ex3": _table_rows(ex3b, key, T[key]["values"], comp["ex3"])}
    print(f"  tables done in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    a0 = tab_rows["alpha"]["ex3"][0]
    summary["tables"] = {k: {s: [(r["feasible"], r["psi"], r["ell"], r["t2_derived"], r["t2_printed"])
                                 for r in v[s]] for s in v}
                         for k, v in tab_rows.items()}
    n_ex1 = {k: sum(r[k] is not None if k.startswith("t2") else r[k] for v in tab_rows.values() for r in v["ex1"])
             for k in ("feasible", "t2_derived", "t2_printed")}
    ex1_none = sum(n_ex1.values()) == 0
    find.append(["Tables 1-3 (Example 1): ψ, ℓ", "36 (ψ, ℓ) pairs, ψ 0.0107-1.5373",
                 f"feasible points of 36: Thm 1 on published K {n_ex1['feasible']}, Thm 2 printed "
                 f"{n_ex1['t2_printed']}, Thm 2 derived {n_ex1['t2_derived']}",
                 ("**infeasible**: Example 1's LMIs (Theorem 1 and Theorem 2 in both forms) are infeasible at every "
                  "table point, so no ψ or ℓ exists to compare; Example 3 is shown as a reference for the trends only")
                 if ex1_none else "some Example 1 points are feasible: see the tables"])
    ratios = [T[k]["psi"][i] / r["t2_printed"] for k in T for i, r in enumerate(tab_rows[k]["ex3"])
              if r["t2_printed"] and T[k]["values"][i] > 0]
    ratios1 = [T[k]["psi"][i] / r["psi"] for k in T for i, r in enumerate(tab_rows[k]["ex3"])
               if r["feasible"] and r["psi"] and T[k]["values"][i] > 0]
    if ratios and ratios1:
        find.append(["Tables: paper's ψ against Example 3's (reference)", "ψ 0.0107-1.5373",
                     f"paper ψ / Ex. 3 Thm 2 (printed) synthesis ψ: {min(ratios):.1f}-{max(ratios):.1f}; "
                     f"paper ψ / Ex. 3 Thm 1 (published K) ψ: {min(ratios1):.1f}-{max(ratios1):.1f} (nonzero ᾱ, γ̄)",
                     "different systems (the tables are Example 1's): the ratio shows the size of the gap, not an "
                     "error; Example 1's own LMIs give no ψ at all"])
    find.append(["Tables: base point of the sweeps", "text: ᾱ = β̄ = γ̄ = 0.13",
                 f"the 0.10 column is identical in all three tables: {same} (ψ, ℓ) = {base['alpha']}",
                 "**derivation from the paper's own data**: the tables were computed at ᾱ = β̄ = γ̄ = 0.10, "
                 "not at the 0.13 of the text; we sweep around 0.10"])
    find.append(["Table 3: ψ ∝ γ̄²", "—", f"ψ/γ̄² in the paper's Table 3 spans {ratio.min():.2f}-{ratio.max():.2f}",
                 "**paper consistent** with the printed ψ = μ̄εγ̄²/(ρ_s min λ(P)) and with (ε, P) unchanged across "
                 "the sweep (γ̄ enters no LMI). It does **not** decide between x_aᵀx_a ≤ γ̄² (the proofs) and "
                 "‖x_a‖ ≤ γ̄² (eq. (2) as printed): the printed ψ contains γ̄² under either reading. ψ at γ̄=0.02 is "
                 "rounded (0.0107)"])
    find.append(["Table 3: ℓ = max(μ̄V(0)/λ, ψ)", "—", f"paper's ℓ equals max({floor}, ψ) in every column: {ell_rule}",
                 "paper consistent with eq. for ℓ"])
    find.append(["Tables: unknown x0", "not stated",
                 f"ℓ ≥ μ̄‖x̃0‖² gives ‖x̃0‖ ≤ √(ℓ/μ̄) = {x0_bound:.3f} (μ̄ = {mb_base:.4f} at β̄ = 0.1)",
                 "**unknown initial state x0**: the paper's x0 is small (ours, [1, −1], has norm 1.414), so our ℓ "
                 "cannot match even where feasible"])
    find.append(["Table 1: ψ at ᾱ = 0", "0.2262",
                 f"Ex. 3 reference: ε = {_f(a0['eps'])}, ψ = {_f(a0['psi'])}",
                 "**derivation**: with ᾱ = 0, x_a enters no LMI block except −εI, so inf ε = 0 and ψ → 0 (also in "
                 "the printed form); a positive ψ at ᾱ = 0 means the paper did not minimise ε (objective unknown)"])
    if nonmono:
        idx = [T["beta"]["values"].index(v) for v in nonmono]
        find.append(["Table 2: ℓ at β̄ = " + ", ".join(f"{v:g}" for v in nonmono),
                     ", ".join(f"{ell_b[i]} (neighbours {ell_b[i - 1]}, {ell_b[i + 1]})" for i in idx),
                     "— (Example 1 infeasible)",
                     "breaks the otherwise monotone decrease of the paper's ℓ in β̄: possibly a **typo** "
                     "(unverifiable)"])

    L += ["## Tables 1-3 (ψ and ℓ against ᾱ, β̄, γ̄; Example 1)", "",
          "The tables sit in the Example 1 section. Their 0.10 columns coincide "
          f"({'yes' if same else 'no'}: (ψ, ℓ) = {base['alpha']} in all three), so the sweeps are run around "
          "ᾱ = β̄ = γ̄ = 0.10 (the text's 0.13 is not the tables' base point). Each point: Theorem 1 on the "
          "published gains (ψ, ℓ; one DPP-compiled problem per sweep, `lmi.sweep`), and ψ of Theorem 2's own "
          "synthesis LMIs (their ε and block-diagonal P, as the paper computes its tables) in the printed and the "
          "derived form (one compiled problem per form and system). ℓ uses rsw's x0 = [1, −1] (the paper's x0 is "
          "unknown; see findings). Example 3 (same base point, its own ρ_s = 0.1, ρ_u = 0.4, μ = 1.1) is a "
          "reference for the trends only — it is not the tables' system.", ""]
    for key in ("alpha", "beta", "gamma"):
        sym = {"alpha": "ᾱ", "beta": "β̄", "gamma": "γ̄"}[key]
        rows = []
        for i, v in enumerate(T[key]["values"]):
            r1, r3 = tab_rows[key]["ex1"][i], tab_rows[key]["ex3"][i]
            def cell(x: float | None) -> str:
                return "infeasible" if x is None else _f(x)

            rows.append([f"{v:g}", T[key]["psi"][i], T[key]["ell"][i],
                         cell(r1["psi"] if r1["feasible"] else None), cell(r1["t2_printed"]), cell(r1["t2_derived"]),
                         cell(r3["psi"] if r3["feasible"] else None), _f(r3["ell"]) if r3["feasible"] else "—",
                         cell(r3["t2_printed"]), cell(r3["t2_derived"])])
        L += [f"### {T[key]['title']}", ""]
        L += _table([sym, "paper ψ", "paper ℓ", "Ex. 1 Thm 1 ψ", "Ex. 1 Thm 2 printed ψ", "Ex. 1 Thm 2 derived ψ",
                     "Ex. 3 Thm 1 ψ (ref.)", "Ex. 3 Thm 1 ℓ (ref.)", "Ex. 3 Thm 2 printed ψ (ref.)",
                     "Ex. 3 Thm 2 derived ψ (ref.)"], rows)
        L += [""]
    psi3 = [r["psi"] for r in tab_rows["alpha"]["ex3"] if r["feasible"]]
    mono = all(b >= a - 1e-9 for a, b in itertools.pairwise(psi3))
    L += [f"Trend check on the Example 3 reference: ψ non-decreasing in ᾱ: {mono}; the paper's statement "
          "'ψ increases with a larger attack intensity' can only be checked in trend, not in value.", ""]

    # ---------------- beta = 0.4 claim
    bc = PAPER_BETA_CLAIM
    ex1_04 = _with(ex1, beta_bar=bc)
    c04 = bounds.c_factor(bc, p1["rho_s"], p1["rho_u"])
    b04_t1 = lmi.theorem1(ex1_04, diagnose=False)
    b04_t2 = lmi.theorem2(ex1_04, diagnose=False)
    b04_t2p = lmi.theorem2(ex1_04, diagnose=False, form="printed")
    ex1_b0 = lmi.theorem2(_with(ex1, beta_bar=0.0), diagnose=False)
    ex1_b0p = lmi.theorem2(_with(ex1, beta_bar=0.0), diagnose=False, form="printed")
    ctrl = [int(np.linalg.matrix_rank(np.hstack([np.linalg.matrix_power(ex1.A[p], i) @ ex1.B[p]
                                                 for i in range(ex1.n_x)]))) for p in range(ex1.n_modes)]
    bmax3 = (1 - p3["rho_s"]) / (1 + p3["rho_u"])  # c < 1 on Example 3
    grid1 = [round(0.02 * i, 2) for i in range(int(bmax3 / 0.02) + 1) if 0.02 * i < bmax3]
    r3_t1 = lmi.sweep(ex3, "beta", grid1, theorem=1)
    t = working(f"the beta feasibility edges of Theorem 2, both forms, bisection to {verdicts.EDGE_TOL}")
    edges = [verdicts.beta_edge(_with(ex3, alpha_bar=a), form, a) for a in (p3["alpha"], 0.10) for form in lmi.FORMS]
    print(f"  edges done in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    b04_ex3_t2 = {form: lmi.theorem2(_with(ex3, beta_bar=bc), diagnose=False, form=form) for form in lmi.FORMS}

    def last_feasible(rows: list[dict[str, Any]]) -> tuple[float | None, float | None]:
        ok = [r["beta"] for r in rows if r["feasible"]]
        bad = [r["beta"] for r in rows if not r["feasible"] and (not ok or r["beta"] > max(ok))]
        return (max(ok) if ok else None), (min(bad) if bad else None)

    f1, n1 = last_feasible(r3_t1)
    b04_ex3_t1 = next(r for r in r3_t1 if abs(r["beta"] - bc) < 1e-9) if bc in grid1 else None
    summary["beta_claim"] = {"ex1_thm1": b04_t1.feasible, "ex1_thm2": b04_t2.feasible,
                             "ex1_thm2_printed": b04_t2p.feasible, "ex1_thm2_beta0": ex1_b0.feasible,
                             "ex1_thm2_printed_beta0": ex1_b0p.feasible, "ex3_thm1_last": f1,
                             "edges": [(e.form, e.alpha, e.last_feasible, e.first_not) for e in edges]}
    ex1_dead = not any(r.feasible for r in (e1_t2, e1_t2p, ex1_b0, ex1_b0p))
    b04_all = [b04_t1, b04_t2, b04_t2p]
    find.append([f"Claim: LMIs infeasible at β̄ = {bc} (Example 1)", "infeasible (system still stabilisable)",
                 f"Thm 1: {_status(b04_t1)}; Thm 2 derived: {_status(b04_t2)}; printed: {_status(b04_t2p)}",
                 ("**agrees but uninformative**: Example 1's Theorem 2 LMIs (both forms) are already infeasible at "
                  "β̄ = 0.13 and at β̄ = 0, so β̄ = 0.4 is not the threshold") if ex1_dead and
                 not any(r.feasible for r in b04_all) else
                 "Example 1's LMIs are feasible somewhere below β̄ = 0.4: see the table"])
    find.append(["β̄ feasibility edge of Theorem 2, Example 3 reference", "—",
                 "; ".join(e.sentence() for e in edges),
                 f"Theorem 1 on the published K stays feasible up to β̄ = {_f(f1)} on a 0.02 grid (first infeasible "
                 f"{_f(n1)}); Theorem 2 loses feasibility much earlier, the printed form before the derived one"
                 if all(e.last_feasible is not None for e in edges) and
                 all(ep.first_not <= ed.first_not for ep, ed in zip(edges[1::2], edges[0::2], strict=True))
                 else f"Theorem 1 on the published K stays feasible up to β̄ = {_f(f1)} on a 0.02 grid; see the edges"])
    L += [f"## The claim 'the LMIs become infeasible at β̄ = {bc}' (Example 1)", "",
          f"Example 1 with β̄ = {bc}, everything else as stated: c = β̄(1+ρ_u)/(1−ρ_s) = {c04:.4f} < 1, so "
          f"Theorems 1/2 apply. Controllability rank of (A_p, B_p): {ctrl} (n_x = {ex1.n_x}: stabilisable, as the "
          "paper says).", ""]
    L += _table(["check", "paper", "ours (live)"], [
        [f"Ex. 1, β̄ = {bc}, Thm 1 on published K", "infeasible", _status(b04_t1)],
        [f"Ex. 1, β̄ = {bc}, Thm 2 synthesis, derived / printed", "infeasible",
         f"{_status(b04_t2)} / {_status(b04_t2p)}"],
        ["Ex. 1, β̄ = 0.13 (stated), Thm 2, derived / printed", "feasible", f"{_status(e1_t2)} / {_status(e1_t2p)}"],
        ["Ex. 1, β̄ = 0, Thm 2, derived / printed", "—", f"{_status(ex1_b0)} / {_status(ex1_b0p)}"],
        [f"Ex. 3 ref., β̄ = {bc}, Thm 1 on published K", "—",
         _status_row(b04_ex3_t1)],
        [f"Ex. 3 ref., β̄ = {bc}, Thm 2, derived / printed", "—",
         " / ".join(_status(b04_ex3_t2[f]) for f in lmi.FORMS)],
        [f"Ex. 3 ref., Thm 1 β̄ grid 0:0.02:{grid1[-1]:g} (c < 1 up to {bmax3:.3f})", "—",
         f"last feasible {_f(f1)}, first infeasible after it {_f(n1)}"],
    ] + [[f"Ex. 3 ref., Thm 2 {e.form} form, ᾱ = {e.alpha:g}: β̄ edge", "—", e.sentence()] for e in edges])
    L += [""]

    # ---------------- the findings blocks of docs/FINDINGS.md and the README (same numbers, shorter)
    summary["readme"] = [
        f"- The paper's Example 1 is {verdicts.verdict_word(e1_t1)} under Theorem 1 and, in both forms, "
        f"{'infeasible' if both_inf else 'not infeasible'} under Theorem 2 (spectral radii of its published gains "
        f"{_rho(e1_rho)}); the printed Theorem 2 reproduces Example 3's published gains to {_f(d_pri)}. The "
        "built-ins keep the printed gains. Details and the other findings: docs/FINDINGS.md (this line and that "
        "block are written by `scripts/rsw-reproduce`)."]
    findings = [
        f"- Example 1's published K does not make every A_p + B_p K_p Schur: spectral radii {_rho(e1_rho)}, although "
        f"Theorem 1 assumes it. {e1_read.sentence()}; spectral radii — {verdicts.schur_sentence(e1_read)}. The "
        "built-in keeps the printed gains and the convention u = K_σ̄ x̄.",
        f"- Theorem 2 in both forms (`rsw design --theorem 2 --form printed|derived`): on Example 3 the printed form "
        f"gives {_K(e3_t2p.K)}, {_f(d_pri)} from the published gains; the derived form gives {_K(e3_t2.K)}, "
        f"{_f(d_der, 3)} away. {_cap(verdicts.closest_reading_sentence(readings))}. "
        f"Built-in `example3`: {builtin}.",
        f"- Example 1 under Theorem 2: derived {verdicts.verdict_word(e1_t2)}, printed {verdicts.verdict_word(e1_t2p)} "
        f"at the stated parameters; Example 3: Theorem 1 {verdicts.verdict_word(e3_t1)}, Theorem 2 derived "
        f"{verdicts.verdict_word(e3_t2)}, printed {verdicts.verdict_word(e3_t2p)}. "
        f"{e2_t1.sentence()}.",
        "- β̄ edges of Theorem 2 on Example 3 (bisection): " + "; ".join(e.sentence() for e in edges) + ".",
        f"- τ_d*: Example 3's printed 7.9036 follows from eq. (taud) (we get {e3_tau:.5f}); Example 1's printed "
        f"{p1['tau_d_star']} does not (we get {e1_tau:.4f} with its stated ρ_s = {p1['rho_s']}, ρ_u = {p1['rho_u']}).",
        f"- Tables 1-3: Example 1's LMIs give {sum(n_ex1.values())} feasible points of 3 x 36 (Theorem 1, Theorem 2 "
        f"in both forms), so no ψ or ℓ of the tables can be reproduced; the tables' 0.10 column is identical in all "
        f"three tables ({same}), so they were computed at ᾱ = β̄ = γ̄ = 0.10; Table 3's ψ/γ̄² is constant "
        f"({ratio.min():.2f}-{ratio.max():.2f}), which shows that (ε, P) stayed fixed across the sweep and does not "
        "decide between x_aᵀx_a ≤ γ̄² and the printed ‖x_a‖ ≤ γ̄² (the printed ψ has γ̄² either way).",
        "- Every line above is computed by `scripts/rsw-reproduce`, which also writes `docs/REPRODUCTION.md` (the "
        "paper's numbers beside ours); typos and derivations: `docs/DESIGN_NOTES.md`.",
    ]
    summary["findings"] = findings

    seconds = time.perf_counter() - t_start
    head = [
        "# Reproduction of the paper's numbers",
        "",
        f"Generated by `{COMMAND}` (module `rsw_tools.reproduce`); do not edit by hand — rerun the command. "
        f"Generated {_dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')} in {seconds:.1f} s.",
        "",
        f"Machine / solver / versions: {_versions()}.",
        "",
        "## How to read",
        "",
        "* **paper** is the value printed in ../shared/paper/resilient_switched_control.tex (beside the checkout), "
        "copied into "
        "`reproduce.py` as data (`PAPER_*`); **ours** is computed by `rsw_core.lmi` when this file is generated. "
        "Nothing is tuned to make a number agree.",
        "* **feasible (certified)** means the solver's point passed the independent numpy check of every LMI block "
        "(see docs/DESIGN_NOTES.md); INFEASIBLE means no certified point exists (solver status and, where run, the "
        "group-dropping diagnosis are quoted).",
        "* Theorems 1 and 3 are the *derived* form (exact expectations; printed typos fixed, see DESIGN_NOTES.md). "
        "Theorem 2 is shown in both forms: *printed* (the paper's Π̃/Φ̃ blocks read literally, "
        f"{' + '.join(lmi.PRINTED_T2_FIXES)} fixed; `rsw design --theorem 2 --form printed`) and *derived* "
        "(ours). Normalisation everywhere: P_p ⪰ I, minimise ε. ε therefore differs from the paper's by an "
        "unknown scale; ψ is scale-free; ℓ also depends on x0, which the paper does not state (ours: x0 = [1, −1], "
        "x̄0 = 0, mode 1). Steps over ~2 s print one 'working on ...' line to stderr.",
        "* ρ(·) is the spectral radius of A_p + B_p K_p; < 1 is Schur.",
        "* The explanation column names the defensible reason for a difference: derivation, typo, unknown "
        "normalisation of P/ε, unknown x0, infeasibility, gains not Schur, unstated parameters.",
        "",
        "## Findings (paper vs ours)",
        "",
    ]
    head += _table(["item", "paper", "ours (live)", "explanation"], find)
    head += [""]
    L += _laws_section()
    summary["seconds"] = seconds
    return "\n".join(head + L).rstrip() + "\n", summary


LAW_RUNS, LAW_STEPS, LAW_REACH = 100, 300, 1e-3


def _laws_section() -> list[str]:
    """The paper's Section 3.2 claims against the reference simulator (computed live)."""
    from rsw_core.linalg import sqnorm
    from rsw_core.simulate import simulate

    out = ["", "## Switching laws (Section 3.2, Examples 2 and 3)", "",
           f"Reference simulator, {LAW_RUNS} runs x {LAW_STEPS} steps, seed 1, alpha_bar = beta_bar = gamma = 0.13 "
           "(the paper states no attack rates for Example 2), deception uniform in the ball. Also shown by "
           "`scripts/rsw compare SCENARIO --steps 300`.", ""]
    rows, stats = [], {}
    for name in ("example2", "example3-mixed-feasible", "example3-mixed"):
        sc = scenario.load(name).with_overrides(steps=LAW_STEPS)
        for law in ("time", "state", "mixed"):
            tr = simulate(sc.with_overrides(law=law), runs=LAW_RUNS)
            below = np.sqrt(sqnorm(tr.x)) <= LAW_REACH
            stays = np.flip(np.cumprod(np.flip(below, axis=1), axis=1), axis=1).astype(bool)
            reach = [int(np.argmax(r)) for r in stays if r.any()]
            sw = float((np.diff(tr.sigma, axis=1) != 0).sum(axis=1).mean())
            stats[(name, law)] = (float(tr.ms_x[-1]), sw, float(np.mean(reach)) if reach else None)
            rows.append([name, law, f"{tr.ms_x[-1]:.3g}", f"{sw:.1f}",
                         "never" if not reach else f"{np.mean(reach):.1f} ({len(reach)} of {LAW_RUNS} runs)"])
    out += _table(["scenario", "law", "E‖x(N)‖²", "mode switches / run", f"steps to ‖x‖ ≤ {LAW_REACH} for good"],
                  rows)
    e2 = {law: stats[("example2", law)] for law in ("time", "state", "mixed")}
    e3 = {law: stats[("example3-mixed-feasible", law)] for law in ("time", "state", "mixed")}
    conv = e2["mixed"][0] < 1e-8 and e3["mixed"][0] < 1e-8 and e2["time"][0] > 1e-6
    fewer = e2["mixed"][1] < e2["state"][1] and e3["mixed"][1] < e3["state"][1]
    faster = all(d["mixed"][2] is not None and d["state"][2] is not None and d["mixed"][2] < d["state"][2]
                 for d in (e2, e3))
    out += ["", "| paper's claim | measured | verdict |", "|---|---|---|"]
    out.append(f"| asymptotic convergence under deception (mixed), only a neighbourhood (time) | "
               rf"E\|\|x(N)\|\|^2: mixed {e2['mixed'][0]:.2g} / {e3['mixed'][0]:.2g}, time {e2['time'][0]:.2g} / "
               f"{e3['time'][0]:.2g} (Ex. 2 / Ex. 3 feasible) | {'holds' if conv else 'does not hold'} |")
    out.append(f"| fewer switches than the state-dependent law | mixed {e2['mixed'][1]:.1f} vs state "
               f"{e2['state'][1]:.1f} (Ex. 2); {e3['mixed'][1]:.1f} vs {e3['state'][1]:.1f} (Ex. 3) | "
               f"{'holds' if fewer else 'not shown: the counts are (nearly) equal'} |")
    out.append(f"| faster convergence than the state-dependent law | steps to {LAW_REACH}: mixed {e2['mixed'][2]} vs "
               f"state {e2['state'][2]} (Ex. 2); {e3['mixed'][2]} vs {e3['state'][2]} (Ex. 3) | "
               f"{'holds' if faster else 'does not hold'} |")
    out += ["", "Why: under Strategy 2 (u = 0) deception has no path into the loop, so the state law and the "
            "mixed law converge to zero whatever x_a is; the time law feeds x_a through u = K x_a and settles at a "
            "floor. Example 3's open-loop modes are both Schur stable (spectral radii 0.78, 0.92), so u = 0 "
            "converges there without switching at all; Example 2's are not (1.03, 1.05) and the state-dependent "
            "switching does the stabilising. `example3-mixed` uses the paper's mu = 2, for which Theorem 3 is "
            "infeasible (see the findings): its numbers carry no guarantee.", ""]
    return out


def _status_row(row: dict[str, Any] | None) -> str:
    if row is None:
        return "not on the grid"
    if row["feasible"]:
        return f"feasible (certified), ψ = {_f(row['psi'])}"
    return "INFEASIBLE"


# ------------------------------------------------------------------ benchmark


def _random_scenario(n: int, m: int, seed: int) -> Scenario:
    """m random modes, n states, n_u = max(1, n//2); A_p scaled to spectral radius 1.05, (A_p, B_p) controllable."""
    nu = max(1, n // 2)
    rng = np.random.default_rng(seed)
    A: list[np.ndarray] = []
    B: list[np.ndarray] = []
    while len(A) < m:
        a = rng.standard_normal((n, n))
        a *= 1.05 / max(abs(np.linalg.eigvals(a)))
        b = rng.standard_normal((n, nu))
        ctrb = np.hstack([np.linalg.matrix_power(a, i) @ b for i in range(n)])
        if np.linalg.matrix_rank(ctrb) == n and np.linalg.matrix_rank(b) == nu:
            A.append(a)
            B.append(b)
    return scenario.from_dict({
        "name": f"random_n{n}_m{m}", "system": {"A": [x.tolist() for x in A], "B": [x.tolist() for x in B]},
        "controller": {"K": [np.zeros((nu, n)).tolist()] * m},
        "attack": {"alpha_bar": 0.13, "beta_bar": 0.13, "gamma": 0.13},
        "design": {"rho_s": 0.1, "rho_u": 0.4, "mu": 1.1}, "x0": [1.0] * n, "steps": 10, "seed": seed,
    })


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _case(wall: float, r: lmi.Result) -> dict[str, Any]:
    """One timed lmi.* call, split by its own Result: compile and solve are parts of that same wall time."""
    return {"compile_s": r.compile_seconds, "solve_s": r.solve_seconds, "wall_s": wall,
            "other_s": max(0.0, wall - r.compile_seconds - r.solve_seconds), "feasible": r.feasible}


def lmi_bench() -> dict[str, Any]:
    """Seconds for the LMI paths, each from one call: 'wall' the whole lmi.* call (problem construction,
    compilation, solve, numpy certificate, and for Theorem 2 the Theorem 1 re-check); 'compile' cvxpy's own
    compilation_time and 'solve' the solver's solve_time, summed over that call's solves (so both are parts of
    its wall time; 'other' is the rest: construction and certificates). A tiny warm-up SDP runs first so cvxpy's
    one-time start-up is excluded. The random systems (seeded, A_p at spectral radius 1.05, (A_p, B_p)
    controllable) are usually infeasible for Theorem 2 (its Omega block); 'feasible' is reported, and an
    infeasible synthesis skips the Theorem 1 re-check."""
    x = cp.Variable((2, 2), symmetric=True)
    cp.Problem(cp.Minimize(cp.trace(x)), [x >> np.eye(2)]).solve(solver=cp.CLARABEL)
    ex3 = scenario.load("example3")
    out: dict[str, Any] = {}
    out["example3_thm1"] = _case(*_timed(lambda: lmi.theorem1(ex3, diagnose=False)))
    out["example3_thm2"] = _case(*_timed(lambda: lmi.theorem2(ex3, diagnose=False)))
    alphas = [round(0.02 * i, 2) for i in range(12)]
    wall, rows = _timed(lambda: lmi.sweep(ex3, "alpha", alphas, theorem=1))
    comp, solve = sum(r["compile_seconds"] for r in rows), sum(r["solve_seconds"] for r in rows)
    out["example3_sweep12_alpha_thm1"] = {"compile_s": comp, "solve_s": solve, "wall_s": wall,
                                          "other_s": max(0.0, wall - comp - solve),
                                          "feasible": sum(r["feasible"] for r in rows)}
    for n in (2, 4, 8):
        for m in (2, 4):
            sc = _random_scenario(n, m, seed=1000 + 10 * n + m)

            def synth(sc: Scenario = sc) -> lmi.Result:
                return lmi.theorem2(sc, diagnose=False)

            wall, r = _timed(synth)
            syn = r.synthesis if r.synthesis is not None else r
            out[f"random_thm2_nx{n}_m{m}"] = {**_case(wall, r), "n_u": sc.n_u, "synthesis_status": syn.status}
    out["goals"] = {
        "example3_thm2_wall_lt_1s": out["example3_thm2"]["wall_s"] < 1.0,
        "example3_sweep12_wall_lt_10s": out["example3_sweep12_alpha_thm1"]["wall_s"] < 10.0,
        "random_nx8_m4_wall_lt_30s": out["random_thm2_nx8_m4"]["wall_s"] < 30.0,
    }
    return out


def _print_bench(b: dict[str, Any]) -> None:
    print(f"{'case':34} {'wall s':>10} {'compile s':>10} {'solve s':>10} {'other s':>10}  feasible")
    for k, v in b.items():
        if k == "goals":
            continue
        print(f"{k:34} {v['wall_s']:10.3f} {v['compile_s']:10.3f} {v['solve_s']:10.3f} {v['other_s']:10.3f}  "
              f"{v['feasible']}")
    print("goals (reported, not asserted): " + ", ".join(f"{k}={v}" for k, v in b["goals"].items()))


# ------------------------------------------------------------------ entry point


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rsw-reproduce", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", help=f"report path (default: $RSW_ROOT/{DEFAULT_OUT})")
    p.add_argument("--root", help="checkout whose README.md and docs/FINDINGS.md findings blocks to update "
                                  "(default: $RSW_ROOT, unless --out is given)")
    p.add_argument("--bench", action="store_true", help="time the LMIs instead of writing the report")
    p.add_argument("--json", action="store_true", help="with --bench: print one JSON object")
    args = p.parse_args(argv)
    if args.json and not args.bench:
        p.error("--json needs --bench")
    if args.bench:
        print("rsw-reproduce: timing the LMI paths (about a minute) ...", file=sys.stderr, flush=True)
        b = lmi_bench()
        if args.json:
            print(json.dumps(b))
        else:
            _print_bench(b)
        return 0
    print("rsw-reproduce: solving every table and example of the paper (about 15 s) ...", file=sys.stderr, flush=True)
    text, summary = build_report()
    out = Path(args.out) if args.out else Path(os.environ.get("RSW_ROOT", Path.cwd())) / DEFAULT_OUT
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out} ({summary['seconds']:.1f} s)")
    root = Path(os.environ.get("RSW_ROOT", Path.cwd()))
    if not args.out or args.root:
        base = Path(args.root) if args.root else root
        for rel, key in (("README.md", "readme"), (str(Path("docs") / "FINDINGS.md"), "findings")):
            path = base / rel
            if update_readme(path, summary[key]):
                print(f"updated the findings block of {path}")
            else:
                print(f"{path} has no {README_BEGIN} ... {README_END} block; not changed", file=sys.stderr)
    return 0


README_BEGIN = "<!-- rsw-reproduce: findings (generated; do not edit) -->"
README_END = "<!-- /rsw-reproduce: findings -->"


def update_readme(path: Path, lines: Sequence[str]) -> bool:
    """Replace a file's generated findings block (README.md, docs/FINDINGS.md); False if file or markers miss."""
    if not path.exists():
        return False
    text = path.read_text()
    if README_BEGIN not in text or README_END not in text:
        return False
    pre, rest = text.split(README_BEGIN, 1)
    _, post = rest.split(README_END, 1)
    path.write_text(pre + README_BEGIN + "\n" + "\n".join(lines) + "\n" + README_END + post)
    return True


if __name__ == "__main__":
    sys.exit(main())
