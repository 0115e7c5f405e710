"""The verdicts our docs state about the paper's LMIs, each computed here and worded from its numbers.

Used by rsw_tools.reproduce (docs/REPRODUCTION.md and the README's findings block) and rsw_tools.beyond
(docs/BEYOND.md), so a sentence cannot say more than the computation behind it. No rclpy here.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rsw_core import bounds, lmi, scenario
from rsw_core.scenario import Scenario

EDGE_TOL = 0.005  # bisection width for the beta feasibility edges
EDGE_SOLVER = "CLARABEL"  # near the edge Clarabel may fail numerically; SCS's 200k iterations would take minutes


def working(what: str) -> float:
    """One line to stderr before a step that takes more than a couple of seconds; returns the start time."""
    print(f"working on {what} ...", file=sys.stderr, flush=True)
    return time.perf_counter()


def with_attack(sc: Scenario, **over: Any) -> Scenario:
    """A copy of sc with attack fields (alpha_bar, beta_bar, gamma) and/or K replaced, stated figures dropped."""
    d = sc.to_dict()
    for k in ("alpha_bar", "beta_bar", "gamma"):
        if k in over:
            d["attack"][k] = over[k]
    if "K" in over:
        d["controller"]["K"] = np.asarray(over["K"], float).tolist()
    d["stated"] = {}  # the stated figures would constrain dwell; irrelevant to the LMIs
    return scenario.from_dict(d)


def status(r: lmi.Result) -> str:
    """'feasible (certified)', 'INFEASIBLE (...)' or the not-applicable status, with the conflicting groups."""
    if r.feasible:
        return "feasible (certified)"
    s = r.status or "infeasible"
    if r.status and r.status.startswith("not applicable"):
        return s
    extra = f"; dropping {', '.join(r.conflicts)} restores feasibility" if r.conflicts else ""
    return f"INFEASIBLE ({s}{extra})"


def verdict_word(r: lmi.Result) -> str:
    if r.feasible:
        return "feasible"
    if r.status.startswith("not applicable"):
        return "not applicable (c ≥ 1)"
    return "infeasible"


# ------------------------------------------------------------------ beta feasibility edge (Theorem 2)


@dataclass
class Edge:
    """Theorem 2's synthesis LMIs certified feasible at ``last_feasible``, not at ``first_not`` (β̄ grid-free)."""

    form: str
    alpha: float
    last_feasible: float | None
    first_not: float
    first_not_status: str
    solves: int
    tol: float

    def sentence(self) -> str:
        if self.last_feasible is None:
            return (f"Theorem 2 ({self.form} form) at ᾱ = {self.alpha:g}: not certified feasible even at β̄ = 0 "
                    f"({self.first_not_status})")
        return (f"Theorem 2 ({self.form} form) at ᾱ = {self.alpha:g}: certified feasible up to β̄ = "
                f"{self.last_feasible:.3f}, not from β̄ = {self.first_not:.3f} ({self.first_not_status}; "
                f"bisection to {self.tol:g}, {self.solves} solves)")


def beta_edge(sc: Scenario, form: str, alpha: float, tol: float = EDGE_TOL) -> Edge:
    """Bisect β̄ in [0, β̄_c) (c = β̄(1+ρ_u)/(1−ρ_s) < 1) for the edge of Theorem 2's synthesis LMIs.

    One compiled problem per call (the weights are DPP Parameters). Feasible means the numpy certificate
    passed; a solver failure counts as not feasible and is named in ``first_not_status``. Assumes one edge
    (feasible below, not above), which is what the bracket then shows.
    """
    d = sc.design
    assert d.rho_s is not None and d.rho_u is not None and d.mu is not None
    problem = lmi.theorem2_problem(sc.A, sc.B, d.rho_s, d.rho_u, d.mu, form)
    solves = 0

    def feasible(beta: float) -> tuple[bool, str]:
        nonlocal solves
        solves += 1
        r = lmi.theorem2(sc, alpha=alpha, beta=beta, form=form, recheck=False, compiled=problem, diagnose=False,
                         solver=EDGE_SOLVER)
        return r.feasible, ("certified" if r.feasible else r.status.split(":")[0].replace("CLARABEL error", "solver "
                                                                                         "failure"))

    hi = (1.0 - d.rho_s) / (1.0 + d.rho_u)  # c = 1: Theorem 2 does not apply from here on
    hi_status = "c = 1"
    ok, st = feasible(0.0)
    if not ok:
        return Edge(form, alpha, None, 0.0, st, solves, tol)
    lo = 0.0
    while hi - lo > tol:
        mid = round((lo + hi) / 2, 6)
        ok, st = feasible(mid)
        if ok:
            lo = mid
        else:
            hi, hi_status = mid, st
    return Edge(form, alpha, lo, hi, hi_status, solves, tol)


# ------------------------------------------------------------------ Theorem 1 under stated parameters


@dataclass
class Trial:
    """One Theorem 1 check: what was tried (label, parameters), the spectral radii and the result."""

    label: str
    params: dict[str, float]
    radii: list[float]
    result: lmi.Result

    def cell(self) -> str:
        return status(self.result)


@dataclass
class Trials:
    what: str
    trials: list[Trial] = field(default_factory=list)

    def all_infeasible(self) -> bool:
        return all(not t.result.feasible for t in self.trials)

    def sentence(self) -> str:
        feas = [t.label for t in self.trials if t.result.feasible]
        tried = "; ".join(t.label for t in self.trials)
        if not feas:
            conf = sorted({g for t in self.trials for g in t.result.conflicts})
            why = f" (dropping {', '.join(conf)} restores feasibility in some)" if conf else ""
            return f"Theorem 1 is infeasible for {self.what} under every case tried ({tried}){why}"
        if len(feas) == len(self.trials):
            return f"Theorem 1 is feasible for {self.what} under every case tried ({tried})"
        return f"Theorem 1 for {self.what} is feasible only with {', '.join(feas)} (tried: {tried})"


def example2_theorem1(sc: Scenario | None = None, rho_us: Sequence[float] | None = None,
                      mu: float = 1.05, diagnose: bool = True) -> Trials:
    """Theorem 1 (derived form) for Example 2's published gains: ρ_s and μ are Example 2's own (0.1, 1.05),
    ρ_u is stated by none of the paper's Example 2 text, so each of 0.3 (Ex. 1), 0.4 (Ex. 3) and the
    largest with c < 1 (minus 0.01) is tried, at the scenario's ᾱ, β̄."""
    sc = sc or scenario.load("example2")
    rs = sc.design.rho_s
    assert rs is not None
    b = sc.design_rates[1]
    if rho_us is None:
        top = (1.0 - rs) / b - 1.0 - 0.01 if b > 0 else 10.0
        rho_us = [0.3, 0.4, round(top, 2)]
    out = Trials(f"{sc.name}'s gains (ρ_s = {rs:g}, μ = {mu:g}, ᾱ = {sc.design_rates[0]:g}, β̄ = {b:g})")
    for ru in rho_us:
        r = lmi.theorem1(sc, rho_u=ru, mu=mu, diagnose=diagnose)
        out.trials.append(Trial(f"ρ_u = {ru:g}", {"rho_u": ru, "mu": mu}, lmi.spectral_radii(sc.A, sc.B, sc.K), r))
    return out


def k_readings(K: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The readings of a published gain pair tried: as printed (u = K_σ̄ x̄), u = −K_{3−p} x (sign and mode
    labels swapped), and K₂ transposed (square K only)."""
    out = [("as printed, u = K_p x̄", K)]
    if K.shape[0] == 2:
        out.append(("u = −K_{3−p} x̄", -K[::-1]))
    if K.shape[1] == K.shape[2]:
        out.append(("K₂ᵀ in place of K₂", np.stack([K[0], K[1].T])))
    return out


def example1_readings(sc: Scenario | None = None, diagnose: bool = True) -> Trials:
    """Theorem 1 (derived form, the scenario's ρ_s, ρ_u, μ) for each reading of Example 1's published K."""
    sc = sc or scenario.load("example1")
    d = sc.design
    out = Trials(f"{sc.name} (ρ_s = {d.rho_s:g}, ρ_u = {d.rho_u:g}, μ = {d.mu:g}, ᾱ = {sc.design_rates[0]:g}, "
                 f"β̄ = {sc.design_rates[1]:g})")
    for label, K in k_readings(sc.K):
        r = lmi.theorem1(sc, K=K, diagnose=diagnose)
        out.trials.append(Trial(label, {}, lmi.spectral_radii(sc.A, sc.B, K), r))
    return out


def schur_sentence(trials: Trials) -> str:
    """Which readings make every A_p + B_p K_p Schur, from the radii."""
    parts = []
    for t in trials.trials:
        rs = ", ".join(f"{x:.3f}" for x in t.radii)
        parts.append(f"{t.label}: {rs} ({'both Schur' if max(t.radii) < 1 else 'not Schur'})")
    return "; ".join(parts)


# ------------------------------------------------------------------ which reading of Theorem 2 gives the gains


@dataclass
class Reading:
    fixes: tuple[str, ...]
    result: lmi.Result
    dist: float | None  # max |K - K_paper| over entries


def printed_readings(sc: Scenario, K_paper: Any,
                     options: Sequence[tuple[str, ...]] = ((), ("conn2_Ap",), ("conn2_Ap", "phi_sign"),
                                                           ("conn2_Ap", "theta4"),
                                                           ("conn2_Ap", "phi_sign", "theta4")),
                     known: dict[tuple[str, ...], lmi.Result] | None = None) -> list[Reading]:
    """Theorem 2's printed LMIs under each set of proof-shown fixes: how far each one's gains are from the paper's.
    ``known`` holds results already computed (by fixes), reused instead of solved again."""
    out = []
    Kp = np.asarray(K_paper, float)
    for fx in options:
        r = (known or {}).get(tuple(fx)) or lmi.theorem2(sc, form="printed", fixes=fx, diagnose=False)
        dist = None if r.K is None else float(np.max(np.abs(np.stack(r.K) - Kp)))
        out.append(Reading(tuple(fx), r, dist))
    return out


def closest_reading_sentence(readings: list[Reading]) -> str:
    scored = [r for r in readings if r.dist is not None]
    if not scored:
        return "no reading of the printed Theorem 2 is feasible for Example 3"
    best = min(scored, key=lambda r: r.dist or 0.0)
    rest = sorted(r.dist for r in scored if r is not best and r.dist is not None)
    name = " + ".join(best.fixes) if best.fixes else "fully literal"
    return (f"the reading closest to the published gains is '{name}' (max |ΔK| = {best.dist:.4f}; the others: "
            + ", ".join(f"{d:.3f}" for d in rest) + ")")


def psi_of_synthesis(r: lmi.Result, sc: Scenario, beta: float, gamma: float) -> float | None:
    """ψ = μ̄ ε γ̄²/(ρ_s min λ(P)) from Theorem 2's own synthesis LMIs (block-diagonal P), as the paper's tables."""
    syn = r if r.theorem == "2-synthesis" else r.synthesis
    if syn is None or not syn.feasible or syn.P is None or syn.eps is None:
        return None
    d = sc.design
    assert d.rho_s is not None and d.rho_u is not None and d.mu is not None
    mb = bounds.mu_bar(d.mu, beta, d.rho_s, d.rho_u)
    return float(bounds.psi(mb, syn.eps, gamma, d.rho_s, syn.P))
