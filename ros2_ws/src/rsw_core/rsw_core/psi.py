"""Which bound applies to a scenario, decided once for every study that compares a run with it.

`rsw stress`, the Monte Carlo aggregates (`rsw run --runs`, `rsw mc`), the gallery and the
exact-moment analysis all ask the same question: what does the theory promise for these gains at
these design rates, and where does that promise come from? The answer, in order:

1. a value given on the command line (``--psi``);
2. the state and mixed laws (Theorem 3 promises asymptotic stability): ψ = 0, tested against the
   threshold ``CONVERGED_FRACTION * ||x0||²``;
3. ``stated.psi`` of the scenario (what `rsw design --write` stores);
4. Theorem 1 with the scenario's own gains;
5. only where asked (``theorem2_fallback``, the gallery's sweeps of Example 1): Theorem 2's ψ for the
   gains it synthesises, which are *not* the simulated ones, and the source says so.

ψ bounds lim sup E||x̃(k)||² of the augmented state x̃ = [x(k); x̄(k-1)] (Theorem 1), so a study
compares it with that quantity, never with E||x(k)||² alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rsw_core.linalg import sqnorm
from rsw_core.scenario import Scenario, ScenarioError

CONVERGED_FRACTION = 1e-6
"""Theorem 3's convergence, made testable: the tail must fall below this fraction of ||x0||²."""

QUANTITY_TIME = "E||xtilde(k)||^2, xtilde = [x(k); xbar(k-1)]"
QUANTITY_CONVERGENCE = "E||x(k)||^2"


@dataclass(frozen=True)
class Bound:
    """The bound a study tests against.

    Attributes:
        psi: the mean-square bound (None: the theory gives none; 0.0: Theorem 3's convergence).
        threshold: what a run's tail is compared with (psi, the convergence threshold, or inf).
        source: where psi comes from, in words, for reports.
        theorem: "1", "2", "3", or None (given or stated).
        quantity: the quantity psi bounds (QUANTITY_TIME or QUANTITY_CONVERGENCE).
        eps, tau_d_star: the LMI figures behind psi, when an LMI was solved.
        K: the gains psi holds for when they are not the scenario's (Theorem 2 fallback), else None.
    """

    psi: float | None
    threshold: float
    source: str
    theorem: str | None = None
    quantity: str = QUANTITY_TIME
    eps: float | None = None
    tau_d_star: float | None = None
    K: list[list[list[float]]] | None = field(default=None)


def applicable_bound(sc: Scenario, psi: float | None = None, *, theorem2_fallback: bool = False) -> Bound:
    """The bound that applies to `sc` (see the module docstring for the order).

    Args:
        sc: the scenario (its gains, design rates and switching law).
        psi: a bound given by the user; wins over everything else.
        theorem2_fallback: when Theorem 1 is infeasible, try Theorem 2 (for synthesised gains).

    Raises:
        ScenarioError: never for Theorem 1/2 inapplicability (that is reported in ``source``).
    """
    if psi is not None:
        return Bound(psi, psi, "--psi")
    if sc.switching.law != "time":
        x0 = float(sqnorm(sc.x0))
        return Bound(0.0, CONVERGED_FRACTION * x0, "Theorem 3 (asymptotic stability): threshold "
                     f"{CONVERGED_FRACTION:g} ||x0||^2", theorem="3", quantity=QUANTITY_CONVERGENCE)
    if "psi" in sc.stated:
        v = float(sc.stated["psi"])
        return Bound(v, v, "stated.psi of the scenario")
    from rsw_core import lmi

    try:
        r1 = lmi.theorem1(sc, diagnose=False)
    except ScenarioError as exc:
        return Bound(None, math.inf, f"Theorem 1 not applicable: {exc}")
    value = r1.figures.get("psi") if r1.feasible else None
    if value is not None:
        return Bound(float(value), float(value), "Theorem 1 analysis of the scenario's gains at its design rates",
                     theorem="1", eps=r1.eps, tau_d_star=r1.figures.get("tau_d_star"))
    why1 = (r1.status or "infeasible") + ("; " + "; ".join(r1.notes) if r1.notes else "")
    if not theorem2_fallback:
        return Bound(None, math.inf, f"Theorem 1 gives no psi for these gains ({why1})")
    try:
        r2 = lmi.theorem2(sc, diagnose=False)
    except ScenarioError as exc:
        return Bound(None, math.inf, f"Theorem 1 infeasible ({why1}); Theorem 2 not applicable: {exc}")
    v2 = r2.figures.get("psi") if r2.feasible else None
    if v2 is None:
        why2 = (r2.status or "infeasible") + ("; " + "; ".join(r2.notes) if r2.notes else "")
        return Bound(None, math.inf, f"Theorem 1 infeasible ({why1}); Theorem 2 infeasible ({why2})")
    import numpy as np

    return Bound(float(v2), float(v2), f"Theorem 1 infeasible for the scenario's gains ({why1}); psi is Theorem 2's, "
                 "for the gains it synthesised, not the simulated ones", theorem="2", eps=r2.eps,
                 tau_d_star=r2.figures.get("tau_d_star"), K=[np.asarray(k).tolist() for k in (r2.K or [])])
