"""The paper's LMI conditions (Theorems 1-3, Corollaries 1-3) in cvxpy, with numpy certificates.

Everything acts on xtilde = [x; xbar(k-1)] (2 n_x) and xi = [xtilde; x_a] (3 n_x). The
"derived" form builds every expectation exactly from the closed loop, by enumerating the
distinct (alpha, beta) outcomes; the "printed" form reads the paper's matrices literally (Theorem 2:
only the typos in PRINTED_T2_FIXES fixed), for comparison. See docs/DESIGN_NOTES.md for the derivations.

One shape for every theorem (after python-control's optimal.py): ``theoremN_problem`` builds an
``LMIProblem`` (variables, one ``build`` that writes the blocks for cvxpy and for numpy alike,
normalisation, compile/solve/certify/diagnose); ``theoremN`` runs it on a scenario and returns a
``Result``. A solver status is never trusted on its own: every returned point is re-checked in numpy
(largest eigenvalue of each block, smallest of each P) against a stated tolerance.
No rclpy here.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
from cvxpy.atoms.affine.bmat import bmat as _cvxpy_bmat
from cvxpy.atoms.norm import norm as cp_norm

from rsw_core import bounds
from rsw_core.bounds import alpha_given_delivery
from rsw_core.linalg import Array
from rsw_core.scenario import Scenario, ScenarioError

cp_bmat: Callable[..., Any] = _cvxpy_bmat  # untyped in cvxpy

FORMS = ("derived", "printed")
VARIANTS = ("thm1", "cor1", "cor2", "cor3")
TOL = 1e-7  # relative tolerance of the numpy certificate (times max(1, ||P||, eps))
P_CAP = 1e4  # only used by the "best margin" diagnostic of infeasible problems

# A synchronous outcome is (y, b, z): xbar(k) = y x(k) + b xbar(k-1) + z x_a(k).
OUT_CLEAN = (1.0, 0.0, 0.0)  # alpha = 0, beta = 0
OUT_DECEIVED = (0.0, 0.0, 1.0)  # alpha = 1, beta = 0
OUT_DOS = (0.0, 1.0, 0.0)  # beta = 1 (alpha irrelevant: the packet is lost either way)


# ---------------------------------------------------------------- probabilities


def sync_weights(alpha: float, beta: float, dependent: bool) -> dict[tuple[float, float, float], float]:
    """Probabilities of the three distinct synchronous outcomes."""
    if dependent:
        return {OUT_CLEAN: 1.0 - alpha - beta, OUT_DECEIVED: alpha, OUT_DOS: beta}
    return {OUT_CLEAN: (1.0 - alpha) * (1.0 - beta), OUT_DECEIVED: alpha * (1.0 - beta), OUT_DOS: beta}


# ---------------------------------------------------------------- closed-loop maps


def sync_map(A: Array, B: Array, K: Array, out: tuple[float, float, float]) -> Array:
    """H with xtilde(k+1) = H xi for one synchronous outcome (eqs. clo-sy1 / clo-sy2)."""
    n = A.shape[0]
    y, b, z = out
    G = np.vstack([B @ K, np.eye(n)])  # xtilde(k+1) = [A x; 0] + G xbar(k)
    F = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), np.zeros((n, n))]])
    S1 = np.hstack([np.eye(n), np.zeros((n, n))])
    S2 = np.hstack([np.zeros((n, n)), np.eye(n)])
    return np.hstack([F + G @ (y * S1 + b * S2), z * G])


def async_map(A_p: Array, B_p: Array, K_q: Array) -> Array:
    """Abar_pq: plant in mode p, controller still in mode q, packet lost (eq. asy-clo)."""
    n = A_p.shape[0]
    return np.block([[A_p, B_p @ K_q], [np.zeros((n, n)), np.eye(n)]])


def expected_next(P: Array, A: Array, B: Array, K: Array, alpha: float, beta: float,
                  dependent: bool = False) -> Array:
    """M with E{xtilde(k+1)^T P xtilde(k+1) | xi} = xi^T M xi (synchronous stage, exact)."""
    M = np.zeros((3 * A.shape[0],) * 2)
    for out, w in sync_weights(alpha, beta, dependent).items():
        H = sync_map(A, B, K, out)
        M += w * H.T @ P @ H
    return M


def spectral_radii(A: Array, B: Array, K: Array) -> list[float]:
    """rho(A_p + B_p K_p) per mode: Theorem 1 assumes every closed loop is Schur (< 1)."""
    return [float(max(abs(np.linalg.eigvals(A[p] + B[p] @ K[p])))) for p in range(A.shape[0])]


# ---------------------------------------------------------------- generic helpers


def _is_expr(x: Any) -> bool:
    return isinstance(x, cp.Expression)


def _bmat(rows: list[list[Any]]) -> Any:
    if any(_is_expr(b) for r in rows for b in r):
        return cp_bmat(rows)
    return np.block([[np.asarray(b, dtype=float) for b in r] for r in rows])


def _sym(M: Any) -> Any:
    return (M + M.T) / 2


def _blkdiag(*mats: Any) -> Any:
    sizes = [(m.shape[0], m.shape[1]) for m in mats]
    rows = []
    for i, m in enumerate(mats):
        row = []
        for j in range(len(mats)):
            row.append(m if i == j else np.zeros((sizes[i][0], sizes[j][1])))
        rows.append(row)
    return _bmat(rows)


def _val(x: Any) -> Any:
    """Numeric value of a cvxpy Parameter/Variable or pass a number through."""
    return x.value if isinstance(x, (cp.Parameter, cp.Variable, cp.Expression)) else x


# ---------------------------------------------------------------- one problem shape

Blocks = dict[str, list[Any]]
"""Named groups of symmetric matrices (cvxpy expressions when building, numpy arrays when certifying)."""
Values = dict[str, Any]
"""Decision variables by name: a list per name (one per mode, None where a block is absent) and "eps"."""
Weights = Mapping[str, Any]
"""Outcome weights by name: cvxpy Parameters (DPP) when building, floats when certifying."""
BuildFn = Callable[[Values, Weights], tuple[Blocks, Blocks]]


@dataclass
class LMIProblem:
    """One LMI problem of the paper: variables, block groups, normalisation, objective.

    ``build(v, w) -> (nsd, psd)`` is the only place a theorem's blocks are written: called on cvxpy
    variables it gives the constraints, called on the solved numpy values it gives the matrices the
    certificate checks. Every ``nsd`` matrix must be negative semidefinite, every ``psd`` one positive
    semidefinite. Normalisation (the LMIs are homogeneous): each matrix in ``normalised`` is ⪰ I, and
    ``eps`` (if any) is minimised. Parameters are shared by every problem ``compile`` makes, so setting
    them once (``set_weights``) serves the main problem and the diagnosis alike.

    Parameters
    ----------
    theorem : str
        Label of the problem ("1", "corollary2", "2-synthesis", "3", ...).
    form : str
        "derived" or "printed" (see the module docstring).
    variables : dict of str to list of cvxpy.Variable or None
        Per-mode decision variables, e.g. ``{"P": [P1, P2]}``; shapes (2 n_x, 2 n_x) for Theorem 1.
    eps : cvxpy.Variable or None
        The scalar ε ≥ 0 of the deception term; None where a problem has none (Corollary 2).
    build : callable
        ``build(values, weights) -> (nsd, psd)``.
    normalised : list of cvxpy.Variable
        Square variables constrained ⪰ I (and ⪯ P_CAP I in the relaxed diagnosis).
    params : dict of str to cvxpy.Parameter
        DPP weights set by ``set_weights``; empty for problems built with numeric rates.
    fixed : dict of str to float
        Numeric weights baked in at build time (the printed forms multiply rates inside matrices).
    capped : list of cvxpy.Variable
        Non-square variables bounded in Frobenius norm by P_CAP in the relaxed diagnosis only.
    lyapunov : callable
        ``lyapunov(values) -> [P_p]``: the Lyapunov matrices whose λ_min must be > 0 and whose norm
        scales the certificate's tolerance.
    extra_psd : callable
        ``extra_psd(values) -> Blocks``: further groups only the certificate checks (Theorem 3's Q_p ≻ 0).
    """

    theorem: str
    form: str
    variables: dict[str, list[Any]]
    eps: cp.Variable | None
    build: BuildFn
    normalised: list[cp.Variable]
    params: dict[str, cp.Parameter] = field(default_factory=dict)
    fixed: dict[str, float] = field(default_factory=dict)
    capped: list[cp.Variable] = field(default_factory=list)
    lyapunov: Callable[[Values], list[Array]] | None = None
    extra_psd: Callable[[Values], Blocks] | None = None
    prob: cp.Problem = field(init=False)
    groups: list[str] = field(init=False)

    def __post_init__(self) -> None:
        self.prob = self.compile()

    def symbolic(self) -> Values:
        """The decision variables as ``build`` takes them."""
        return {**self.variables, "eps": self.eps}

    def weights(self) -> dict[str, cp.Parameter | float]:
        """What ``build`` takes as ``w``: the DPP Parameters and the fixed numeric weights."""
        return {**self.params, **self.fixed}

    def compile(self, drop: Sequence[str] = (), relax: bool = False) -> cp.Problem:
        """The cvxpy problem without the groups in ``drop``; ``relax`` minimises t with every block ⪯ tI."""
        nsd, psd = self.build(self.symbolic(), self.weights())
        if not hasattr(self, "groups"):
            self.groups = [g for g, mats in itertools.chain(nsd.items(), psd.items()) if mats]
        cons: list[Any] = [x >> np.eye(x.shape[0]) for x in self.normalised]
        t = cp.Variable(name="t") if relax else None
        for sign, groups in ((1.0, nsd), (-1.0, psd)):
            for g, mats in groups.items():
                if g in drop:
                    continue
                for M in mats:
                    bound = t * np.eye(M.shape[0]) if t is not None else 0
                    cons.append(M << bound if sign > 0 else M >> -bound)
        if t is not None:
            cons += [x << P_CAP * np.eye(x.shape[0]) for x in self.normalised]
            if self.eps is not None:
                cons.append(self.eps <= P_CAP)
            cons += [cp_norm(x, "fro") <= P_CAP for x in self.capped]
            return cp.Problem(cp.Minimize(t), cons)
        return cp.Problem(cp.Minimize(self.eps) if self.eps is not None else cp.Minimize(0), cons)

    def set_weights(self, values: Mapping[str, float]) -> None:
        """Set every DPP Parameter from ``values`` (keys of ``params``) before a solve."""
        for k, par in self.params.items():
            par.value = values[k]

    def solve(self, solver: str | None = None) -> tuple[str, str]:
        """Solve the main problem; returns (solver used, status)."""
        return _solve(self.prob, solver)

    def values(self) -> Values | None:
        """The solved point as numpy arrays, or None if the solver returned none."""
        first = self.normalised[0]
        if first.value is None:
            return None
        out: Values = {k: [None if x is None else np.asarray(x.value, dtype=float) for x in xs]
                       for k, xs in self.variables.items()}
        out["eps"] = None if self.eps is None or self.eps.value is None else float(self.eps.value)
        return out

    def certify(self, v: Values, weights: Mapping[str, float], tol: float) -> tuple[dict[str, float], float, bool]:
        """Margins per group recomputed in numpy at the point ``v`` (see ``_check``)."""
        eps = v["eps"]
        nsd, psd = self.build({**v, "eps": 0.0 if eps is None else eps}, {**weights, **self.fixed})
        if self.extra_psd is not None:
            psd = {**psd, **self.extra_psd(v)}
        P = self.lyapunov(v) if self.lyapunov is not None else list(v[next(iter(self.variables))])
        return _check(nsd, P, eps, psd, tol)

    def diagnose(self, res: Result, solver: str | None) -> None:
        """Drop each group in turn, try each alone and in pairs, and solve the relaxed problem (into ``res``)."""
        def status(drop: Sequence[str]) -> str:
            return _solve(self.compile(drop), solver)[1]

        ok = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
        groups = self.groups
        res.conflicts += [g for g in groups if status([g]) in ok]
        alone_bad = []
        for g in groups:  # is a group infeasible on its own (with the normalisation)?
            if status([x for x in groups if x != g]) not in ok:
                alone_bad.append(g)
                res.notes.append(f"group {g} is infeasible on its own")
        if len(groups) > 2 and not alone_bad:  # which pairs of groups conflict (all other groups dropped)
            for i, g in enumerate(groups):
                for h in groups[i + 1:]:
                    if status([x for x in groups if x not in (g, h)]) not in ok:
                        res.notes.append(f"groups {g} and {h} conflict on their own")
        relaxed = self.compile([], relax=True)
        _, st = _solve(relaxed, solver)
        if st in ok and relaxed.value is not None:
            res.best_margin = -float(relaxed.value)
        res.notes.append("infeasible: " + (f"dropping any one of {res.conflicts} restores feasibility"
                                           if res.conflicts else
                                           "no single constraint group's removal restores feasibility"))


@dataclass
class Result:
    """What a theorem function returns: verdict, certified point, figures and diagnosis (JSON via to_json).

    K, P, Q are per-mode lists (K_p of shape (n_u, n_x); P_p of shape (2 n_x, 2 n_x) for Theorems 1-2,
    (n_x, n_x) for Theorem 3). ``feasible`` is True only if the numpy certificate passed.
    """

    feasible: bool
    theorem: str
    form: str
    K: list[Array] | None = None
    P: list[Array] | None = None
    Q: list[Array] | None = None
    eps: float | None = None
    figures: dict[str, float | None] = field(default_factory=dict)
    margins: dict[str, float] = field(default_factory=dict)
    tol_abs: float = 0.0
    certified: bool = False
    solver: str = ""
    status: str = ""
    seconds: float = 0.0
    # Of `seconds`: cvxpy's compilation (canonicalization, or DPP re-application) and the solver's own
    # time, summed over every solve of this call (Theorem 2: synthesis and re-check).
    compile_seconds: float = 0.0
    solve_seconds: float = 0.0
    conflicts: list[str] = field(default_factory=list)
    best_margin: float | None = None
    notes: list[str] = field(default_factory=list)
    spectral_radius: list[float] = field(default_factory=list)
    synthesis: Result | None = None  # Theorem 2: the synthesis LMIs' own certificate
    params: dict[str, float] = field(default_factory=dict)  # rho_s, rho_u, mu, ..., alpha_bar, beta_bar used

    def to_json(self) -> dict[str, Any]:
        """The JSON-ready result: matrices as nested lists, ``figures`` merged at the top level."""
        def mats(ms: list[Array] | None) -> list[Any] | None:
            return None if ms is None else [np.asarray(m).tolist() for m in ms]

        out: dict[str, Any] = {
            "feasible": self.feasible, "theorem": self.theorem, "form": self.form,
            "K": mats(self.K), "eps": self.eps, "P": mats(self.P),
        }
        if self.Q is not None:
            out["Q"] = mats(self.Q)
        out.update(dict(self.figures.items()))
        out.update({
            "margins": self.margins, "tol_abs": self.tol_abs, "certified": self.certified,
            "solver": self.solver, "status": self.status, "seconds": self.seconds,
            "compile_seconds": self.compile_seconds, "solve_seconds": self.solve_seconds,
            "conflicts": self.conflicts, "best_margin": self.best_margin, "notes": self.notes,
            "spectral_radius": self.spectral_radius, "params": self.params,
        })
        if self.synthesis is not None:
            out["synthesis"] = self.synthesis.to_json()
        return out


def _run(problem: LMIProblem, res: Result, weights: Mapping[str, float], solver: str | None, tol: float,
         diagnose: bool) -> Values | None:
    """Set weights, solve, certify into ``res``; diagnose if not certified. Returns the certified point."""
    problem.set_weights(weights)
    res.solver, res.status = problem.solve(solver)
    res.compile_seconds += float(getattr(problem.prob, "compilation_time", None) or 0.0)
    stats = problem.prob.solver_stats
    res.solve_seconds += float(getattr(stats, "solve_time", None) or 0.0) if stats is not None else 0.0
    point = problem.values() if res.status != cp.INFEASIBLE else None
    if point is not None:
        res.margins, res.tol_abs, res.certified = problem.certify(point, weights, tol)
        if not res.certified:
            res.notes.append(f"solver reported {res.status} but the numpy certificate failed "
                             f"(tolerance {res.tol_abs:.3g}); treated as infeasible")
    if not res.certified and diagnose:
        problem.diagnose(res, solver)
    return point if res.certified else None


# ---------------------------------------------------------------- solving


def _solve(prob: cp.Problem, solver: str | None) -> tuple[str, str]:
    """Solve with Clarabel, falling back to SCS if Clarabel errors or gives no usable status."""
    order = [solver] if solver else ["CLARABEL", "SCS"]
    last = "not solved"
    for name in order:
        try:
            kwargs: dict[str, Any] = {"eps": 1e-9, "max_iters": 200000} if name == "SCS" else {}
            with warnings.catch_warnings():  # "inaccurate" shows up in the status; the certificate decides
                warnings.simplefilter("ignore", UserWarning)
                run: Any = prob.solve  # cvxpy's solve is untyped
                run(solver=name, **kwargs)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            last = f"{name} error: {exc}"
            continue
        last = str(prob.status)
        if prob.status in (cp.OPTIMAL, cp.INFEASIBLE, cp.OPTIMAL_INACCURATE):
            return name, last
    return order[-1], last


def _check(blocks: Blocks, Pmats: Sequence[Array], eps: float | None, pos: Blocks | None,
           tol: float) -> tuple[dict[str, float], float, bool]:
    """Margins per group: min over blocks of -lambda_max (NSD groups) or lambda_min (PSD groups)."""
    scale = max([1.0] + [float(np.linalg.norm(p, 2)) for p in Pmats] + ([abs(eps)] if eps is not None else []))
    tol_abs = tol * scale
    margins: dict[str, float] = {}
    for name, mats in blocks.items():
        if mats:
            margins[name] = min(-float(np.linalg.eigvalsh(_sym(np.asarray(m, float))).max()) for m in mats)
    for name, mats in (pos or {}).items():
        if mats:
            margins[name] = min(float(np.linalg.eigvalsh(_sym(np.asarray(m, float))).min()) for m in mats)
    margins["P_posdef"] = min(float(np.linalg.eigvalsh(_sym(p)).min()) for p in Pmats)
    ok = all(v >= -tol_abs for k, v in margins.items() if k != "P_posdef") and margins["P_posdef"] > tol_abs
    if eps is not None:
        margins["eps_pos"] = float(eps)
        ok = ok and eps > 0
    return margins, tol_abs, ok


def _design_params(sc: Scenario, rho_s: float | None, rho_u: float | None, mu: float | None,
                   need: Sequence[str]) -> dict[str, float]:
    vals = {"rho_s": rho_s if rho_s is not None else sc.design.rho_s,
            "rho_u": rho_u if rho_u is not None else sc.design.rho_u,
            "mu": mu if mu is not None else sc.design.mu}
    for k in need:
        if vals[k] is None:
            raise ScenarioError(f"design.{k}", "is required by this theorem but missing (set it in the scenario)")
    rs = vals["rho_s"]
    if rs is not None and not 0.0 < rs < 1.0:
        raise ScenarioError("design.rho_s", f"must be in (0, 1), got {rs}")
    return {k: float(v) for k, v in vals.items() if v is not None}


def _check_form(sc: Scenario, form: str) -> None:
    if form not in FORMS:
        raise ScenarioError("form", f"must be one of {', '.join(FORMS)}; got {form!r}")
    if form == "printed" and sc.attack.dependent:
        raise ScenarioError("attack.dependent", "the printed form assumes independent attacks; use form derived")


# ---------------------------------------------------------------- Theorem 1 and corollaries


def _t1_blocks(A: Array, B: Array, K: Array, modes: list[int], variant: str, form: str, rho_s: float,
               rho_u: float, mu: float) -> tuple[Callable[..., Blocks], Callable[..., Blocks]]:
    """Return build(P, eps, w) -> {group: [matrix that must be NSD]} and pos(P) -> PSD groups."""
    n = A.shape[1]
    with_xa = variant != "cor2"
    switched = variant != "cor1"
    maps = {p: {o: sync_map(A[p], B[p], K[p], o) for o in (OUT_CLEAN, OUT_DECEIVED, OUT_DOS)} for p in modes}
    cols = 3 * n if with_xa else 2 * n

    def rhs(Pp: Any, eps: Any) -> Any:
        if with_xa:
            return _blkdiag((1 - rho_s) * Pp, eps * np.eye(n))
        return (1 - rho_s) * Pp

    def pi_derived(p: int, Pp: Any, eps: Any, w: Weights) -> Any:
        tot: Any = 0
        for key, o in (("clean", OUT_CLEAN), ("deceived", OUT_DECEIVED), ("dos", OUT_DOS)):
            H = maps[p][o][:, :cols]
            tot = tot + w[key] * (H.T @ Pp @ H)
        return tot - rhs(Pp, eps)

    def pi_printed(p: int, Pp: Any, eps: Any, w: Weights) -> Any:
        a, b = w["a"], w["b"]
        BK = B[p] @ K[p]
        Id, Z = np.eye(n), np.zeros((n, n))
        chi3 = (1 - a) * (1 - b)
        A1 = np.block([[A[p] + chi3 * BK, b * BK], [chi3 * Id, b * Id]])
        A2 = np.block([[Z, BK], [Z, Id]])
        A3 = np.block([[BK, Z], [Id, Z]])
        A4 = np.vstack([BK, Id])
        at, bt = a * (1 - a), b * (1 - b)

        def q(X: Array, Y: Array) -> Any:
            return X.T @ Pp @ Y

        if variant == "cor1":  # printed Corollary 1: minus sign, no alpha~beta~ term
            var3, cross = at * (1 - b) ** 2 + bt * (1 - a) ** 2, -bt * (1 - a)
        elif variant == "cor2":
            var3, cross = bt, -bt
        elif variant == "cor3":
            var3, cross = at, 0.0
        else:  # printed Theorem 1: "+2 beta~ (1-alpha) A2' P A3" (taken symmetrically)
            var3, cross = at * (1 - b) ** 2 + bt * (1 - a) ** 2 + at * bt, bt * (1 - a)
        p11 = q(A1, A1) + bt * q(A2, A2) + var3 * q(A3, A3) + cross * (q(A2, A3) + q(A3, A2)) - (1 - rho_s) * Pp
        if not with_xa:
            return p11
        p12 = a * (1 - b) * q(A1, A4) - a * bt * q(A2, A4) - at * (1 - b) ** 2 * q(A3, A4)
        p22 = a * (1 - b) * q(A4, A4) - eps * Id
        return _bmat([[p11, p12], [p12.T, p22]])

    def psi_derived(p: int, Pp: Any, eps: Any, w: Weights) -> Any:
        tot: Any = 0
        for key, o in (("psi_clean", OUT_CLEAN), ("psi_deceived", OUT_DECEIVED)):
            H = maps[p][o][:, :cols]
            tot = tot + w[key] * (H.T @ Pp @ H)
        return tot - rhs(Pp, eps)

    def build(P: list[Any], eps: Any, w: Weights) -> Blocks:
        Pm = dict(zip(modes, P, strict=True))
        pi = pi_printed if form == "printed" else pi_derived
        out: Blocks = {"pi": [_sym(pi(p, Pm[p], eps, w)) for p in modes]}
        if switched and variant != "cor3":
            om, ps = [], []
            for p in modes:
                for q in modes:
                    if p == q:
                        continue
                    Ab = async_map(A[p], B[p], K[q])
                    Pl = Pm[q] if (form == "printed" and variant == "cor2") else Pm[p]
                    om.append(_sym(Ab.T @ Pl @ Ab - (1 + rho_u) * Pl))
                ps.append(_sym(psi_derived(p, Pm[p], eps, w)))
            out["omega"] = om
            out["psi"] = ps
        if switched:
            out["jump"] = [_sym(Pm[p] - mu * Pm[q]) for p in modes for q in modes if p != q]
        return out

    def pos(P: list[Any]) -> Blocks:
        return {}

    return build, pos


def _weights(alpha: float, beta: float, dependent: bool) -> dict[str, float]:
    sw = sync_weights(alpha, beta, dependent)
    ad = alpha_given_delivery(alpha, beta, dependent)
    return {"clean": sw[OUT_CLEAN], "deceived": sw[OUT_DECEIVED], "dos": sw[OUT_DOS],
            "psi_clean": 1.0 - ad, "psi_deceived": ad, "a": alpha, "b": beta}


def _variant_rates(variant: str, alpha: float, beta: float) -> tuple[float, float]:
    if variant == "cor2":
        return 0.0, beta
    if variant == "cor3":
        return alpha, 0.0
    return alpha, beta


def theorem1_problem(A: Array, B: Array, K: Array, modes: list[int], variant: str = "thm1", form: str = "derived",
                     rho_s: float = 0.1, rho_u: float = 0.3, mu: float = 1.1,
                     fixed: Mapping[str, float] | None = None) -> LMIProblem:
    """Theorem 1 (or a corollary) for given gains: P_p ⪰ I (shape (2 n_x, 2 n_x)), minimise ε.

    Parameters
    ----------
    A, B, K : ndarray, shapes (m, n_x, n_x), (m, n_x, n_u), (m, n_u, n_x)
    modes : list of int
        0-based modes the problem covers (Corollary 1: one mode).
    variant : {"thm1", "cor1", "cor2", "cor3"}
    form : {"derived", "printed"}
    rho_s, rho_u, mu : float
        Decay and growth rates per step, jump bound.
    fixed : mapping, optional
        The rates {"a": ᾱ, "b": β̄}; required by the printed form, which multiplies them inside the
        matrices (the derived form takes every weight as a DPP Parameter, so one problem serves a sweep).
    """
    n = A.shape[1]
    block_fn, _ = _t1_blocks(A, B, K, modes, variant, form, rho_s, rho_u, mu)
    P = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"P{p + 1}") for p in modes]
    eps = cp.Variable(nonneg=True, name="eps") if variant != "cor2" else None
    params = {k: cp.Parameter(nonneg=True, name=k) for k in ("clean", "deceived", "dos", "psi_clean", "psi_deceived",
                                                               "a", "b")}
    fix: dict[str, float] = {}
    if form == "printed":  # the printed form multiplies rates together (not DPP): built with numeric rates
        if fixed is None:
            raise ValueError("the printed form needs fixed rates")
        fix = {k: float(fixed[k]) for k in ("a", "b")}
        params = {k: v for k, v in params.items() if k not in fix}

    def build(v: Values, w: Weights) -> tuple[Blocks, Blocks]:
        return block_fn(v["P"], v["eps"], w), {}

    return LMIProblem(theorem=_theorem_label(variant), form=form, variables={"P": list(P)}, eps=eps, build=build,
                      normalised=list(P), params=params, fixed=fix)


def _theorem_label(variant: str) -> str:
    return {"thm1": "1", "cor1": "corollary1", "cor2": "corollary2", "cor3": "corollary3"}[variant]


def _figures_t1(variant: str, sc: Scenario, pars: dict[str, float], beta: float, eps: float | None,
                P: list[Array], modes: list[int], gamma: float | None = None) -> dict[str, float | None]:
    """c, mu_bar, tau_d*, psi, ell for the certified point (bounds.py formulas)."""
    rho_s, rho_u, mu = pars["rho_s"], pars.get("rho_u", 0.0), pars.get("mu", 1.0)
    g = sc.attack.bound if gamma is None else gamma
    x0t = np.concatenate([sc.x0, sc.xbar0])
    mode0 = sc.switching.initial_mode
    idx0 = modes.index(mode0 - 1) if (mode0 - 1) in modes else 0
    e = 0.0 if eps is None else eps
    fig: dict[str, float | None] = {"c": None, "mu_bar": None, "tau_d_star": None, "psi": None, "ell": None}
    if variant == "cor1":
        mb = 1.0
    elif variant == "cor3":
        mb = float(mu)
        fig["tau_d_star"] = -math.log(mu) / math.log(1 - rho_s)
    else:
        fig["c"] = bounds.c_factor(beta, rho_s, rho_u)
        mb = bounds.mu_bar(mu, beta, rho_s, rho_u)
        fig["tau_d_star"] = bounds.tau_d_star(mu, beta, rho_s, rho_u)
    fig["mu_bar"] = mb
    fig["psi"] = bounds.psi(mb, e, g, rho_s, P)
    fig["ell"] = bounds.ell(mb, e, g, rho_s, P, x0t, idx0 + 1)
    return fig


def theorem1(sc: Scenario, K: Array | None = None, variant: str = "thm1", form: str = "derived",
             rho_s: float | None = None, rho_u: float | None = None, mu: float | None = None,
             alpha: float | None = None, beta: float | None = None, solver: str | None = None,
             tol: float = TOL, diagnose: bool = True, compiled: LMIProblem | None = None) -> Result:
    """Check Theorem 1 (or Corollary 1-3) for gains K (default: the scenario's).

    Parameters
    ----------
    sc : Scenario
    K : ndarray, shape (m, n_u, n_x), optional
    variant : {"thm1", "cor1", "cor2", "cor3"}
    form : {"derived", "printed"}
    rho_s, rho_u, mu, alpha, beta : float, optional
        Override the scenario's design parameters and attack rates.
    compiled : LMIProblem, optional
        A derived-form ``theorem1_problem`` for the same system and gains, reused across a sweep.

    Returns
    -------
    Result
        ``feasible`` only with a passing numpy certificate; then ``figures`` holds c, μ̄, τ_d*, ψ, ℓ.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}")
    _check_form(sc, form)
    t0 = time.perf_counter()
    need = ["rho_s"] if variant in ("cor1",) else (["rho_s", "mu"] if variant == "cor3" else ["rho_s", "rho_u", "mu"])
    pars = _design_params(sc, rho_s, rho_u, mu, need)
    Kg = sc.K if K is None else np.asarray(K, float)
    a0 = sc.design_rates[0] if alpha is None else alpha
    b0 = sc.design_rates[1] if beta is None else beta
    a, b = _variant_rates(variant, a0, b0)
    modes = [sc.switching.initial_mode - 1] if variant == "cor1" else list(range(sc.n_modes))
    res = Result(feasible=False, theorem=_theorem_label(variant), form=form, K=[Kg[p] for p in modes],
                 spectral_radius=spectral_radii(sc.A, sc.B, Kg), params={**pars, "alpha_bar": a, "beta_bar": b})
    if variant == "cor1" and sc.n_modes > 1:
        res.notes.append(f"Corollary 1 is for one mode; applied to mode {modes[0] + 1} (switching.initial_mode) alone")
    for p, r in enumerate(res.spectral_radius):
        if r >= 1.0:
            res.notes.append(f"A_{p + 1} + B_{p + 1} K_{p + 1} is not Schur (spectral radius {r:.4f}); "
                             f"Theorem 1 assumes it is")
    if variant in ("thm1", "cor2") and bounds.c_factor(b, pars["rho_s"], pars["rho_u"]) >= 1.0:
        res.status = "not applicable: c >= 1"
        res.K = None
        cval = bounds.c_factor(b, pars["rho_s"], pars["rho_u"])
        res.notes.append(f"c = beta_bar (1 + rho_u)/(1 - rho_s) = {cval:.4g} >= 1, so Theorem 1 does not apply")
        res.seconds = time.perf_counter() - t0
        return res
    wv = _weights(a, b, sc.attack.dependent)
    problem = compiled or theorem1_problem(sc.A, sc.B, Kg, modes, variant, form, pars["rho_s"],
                                           pars.get("rho_u", 0.0), pars.get("mu", 1.0), fixed=wv)
    point = _run(problem, res, wv, solver, tol, diagnose=False)
    if point is not None:
        res.P, res.eps = point["P"], point["eps"]
        res.feasible = True
        res.figures = _figures_t1(variant, sc, pars, b, res.eps, res.P, modes)
    else:
        vals = problem.values() if res.status != cp.INFEASIBLE else None
        if vals is not None:
            res.P, res.eps = vals["P"], vals["eps"]
        res.K = None  # never hand back a gain from an infeasible problem
        if diagnose:
            problem.diagnose(res, solver)
    res.seconds = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------- Theorem 2 (synthesis)


def _E(B: Array) -> Array:
    """E_p = [B (B^T B)^{-1}, B_perp]^T, so that E_p B_p = [I; 0]."""
    n, nu = B.shape
    left = B @ np.linalg.inv(B.T @ B)
    if nu == n:
        return np.asarray(left.T)
    u, _, _ = np.linalg.svd(B)
    perp = u[:, nu:]
    return np.asarray(np.hstack([left, perp]).T)


# The printed Theorem 2 read literally, with only the typos a proof step shows AND that the paper's own
# Example 3 gains confirm (docs/DESIGN_NOTES.md, "Typos"). Other readings, for the comparison in
# docs/REPRODUCTION.md: "conn2_Ap" (on by default), "phi_sign", "theta4" (see READINGS).
READINGS: dict[str, str] = {
    "conn2_Ap": "conn2's Xi_q E_p A_q read as Xi_q E_p A_p (App. B: diag(Q_pq, I) with Q_pq = diag(Xi_q E_p, P2_p) "
                "applied to Abar_pq = [A_p, B_p K_q; 0, I] gives Xi_q E_p A_p)",
    "phi_sign": "Phi~12 rows 3-4 with -sqrt(alpha~) R_p, -sqrt(alpha~) P2_p in the x_a column ((con3)'s "
                "Psi12 = alpha Ab1'PAb3 - alpha~ Ab2'PAb3 factors with a minus sign)",
    "theta4": "theta_4 = sqrt(beta~(1-alpha)(2-alpha) + alpha~ beta~) (bounding (con1)'s Pi11 with "
              "X'Y + Y'X <= X'X + Y'Y keeps its alpha~ beta~ A3'PA3 term)",
}
PRINTED_T2_FIXES = ("conn2_Ap",)
"""What ``form="printed"`` fixes; the two other READINGS are proof-shown too, but the published gains
were computed without them (measured in docs/REPRODUCTION.md), so the printed form keeps them as printed.
The P_P^2 of Pi~12's sixth row is read as P_p^2 (notation only)."""
PRINTED_T2_COEFS = ("chi3", "b", "th1", "s", "th2", "th3", "th4", "a1", "a", "sa", "sa3")


def printed_t2_coefficients(alpha: float, beta: float, fixes: Sequence[str] = PRINTED_T2_FIXES) -> dict[str, float]:
    """The scalars of the printed Pi~12 / Phi~12 rows (vartheta_1..4 etc.) at (alpha_bar, beta_bar)."""
    a, b = alpha, beta
    at, bt = a * (1 - a), b * (1 - b)
    sa = math.sqrt(at)
    return {"chi3": (1 - a) * (1 - b), "b": b, "th1": a * (1 - b), "s": math.sqrt(a * bt),
            "th2": math.sqrt(bt * (2 - 2 * a)), "th3": sa * (1 - b),
            "th4": math.sqrt(bt * (1 - a) * (2 - a) + (at * bt if "theta4" in fixes else 0.0)),
            "a1": 1 - a, "a": a, "sa": sa, "sa3": -sa if "phi_sign" in fixes else sa}


def theorem2_problem(A: Array, B: Array, rho_s: float, rho_u: float, mu: float, form: str = "derived",
                     fixes: Sequence[str] = PRINTED_T2_FIXES) -> LMIProblem:
    """Theorem 2's synthesis LMIs in Ξ_p, R¹_p, P¹_p, P²_p (each (n_x, n_x) ⪰ I) and ε; minimise ε.

    Parameters
    ----------
    A, B : ndarray, shapes (m, n_x, n_x), (m, n_x, n_u); every B_p of full column rank
    rho_s, rho_u, mu : float
    form : {"derived", "printed"}
        "derived": one row pair per synchronous outcome (exact expectation), weights are the square
        roots of the outcome probabilities as DPP Parameters (``set_weights(sqrt_weights(...))``).
        "printed": the paper's five Θ row pairs (conn1), Φ̃ (conn3) and (conn2) as printed, with the
        fixes in ``fixes``; its scalars are DPP Parameters too
        (``set_weights(printed_t2_coefficients(...))``), so one problem serves a sweep either way.
    fixes : sequence of str
        Keys of READINGS applied by the printed form (default PRINTED_T2_FIXES).

    Returns
    -------
    LMIProblem
        Variables "P1", "P2", "X11", "X12", "X22", "R1" (lists over modes; X12, X22 None if n_u = n_x);
        K_p = (Ξ¹¹_p)⁻¹ R¹_p.
    """
    m, n, nu = A.shape[0], A.shape[1], B.shape[2]
    unknown = set(fixes) - set(READINGS)
    if unknown:
        raise ValueError(f"unknown readings {sorted(unknown)}; known: {sorted(READINGS)}")
    Es = [_E(B[p]) for p in range(m)]
    V: dict[str, list[Any]] = {
        "P1": [cp.Variable((n, n), symmetric=True, name=f"P1_{p + 1}") for p in range(m)],
        "P2": [cp.Variable((n, n), symmetric=True, name=f"P2_{p + 1}") for p in range(m)],
        "X11": [cp.Variable((nu, nu), name=f"Xi11_{p + 1}") for p in range(m)],
        "X12": [cp.Variable((nu, n - nu), name=f"Xi12_{p + 1}") if n > nu else None for p in range(m)],
        "X22": [cp.Variable((n - nu, n - nu), name=f"Xi22_{p + 1}") if n > nu else None for p in range(m)],
        "R1": [cp.Variable((nu, n), name=f"R1_{p + 1}") for p in range(m)]}
    eps = cp.Variable(nonneg=True, name="eps")
    keys = PRINTED_T2_COEFS if form == "printed" else ("clean", "deceived", "dos", "psi_clean", "psi_deceived")
    params = {k: cp.Parameter(name="c" + k) if k == "sa3" else cp.Parameter(nonneg=True, name="s" + k) for k in keys}
    conn2_Ap = form != "printed" or "conn2_Ap" in fixes
    Zn = np.zeros((n, n))

    def xi(v: Values, p: int) -> Any:
        if n == nu:
            return v["X11"][p]
        return _bmat([[v["X11"][p], v["X12"][p]], [np.zeros((n - nu, nu)), v["X22"][p]]])

    def R(v: Values, p: int) -> Any:
        return v["R1"][p] if n == nu else _bmat([[v["R1"][p]], [np.zeros((n - nu, n))]])

    def common(v: Values, p: int) -> tuple[Any, Any, Any, Any, Any]:
        XE = xi(v, p) @ Es[p]
        P1, P2 = v["P1"][p], v["P2"][p]
        Lam = _blkdiag(XE + XE.T - P1, P2)
        D = _blkdiag((1 - rho_s) * P1, (1 - rho_s) * P2, v["eps"] * np.eye(n))
        return XE, P2, R(v, p), Lam, D

    def schur(Lam: Any, rows: list[list[Any]], D: Any) -> Any:
        """[-diag(Lam, ..., Lam), rows; rows', -D]: the Schur complement of Σ rowsᵀ Q⁻ᵀP⁻¹Q⁻¹ rows ⪯ D."""
        right = _bmat(rows)
        return _sym(_bmat([[_blkdiag(*([-Lam] * (len(rows) // 2))), right], [right.T, -D]]))

    def outcome_rows(XEA: Any, Rp: Any, P2: Any, sw: Weights,
                     keys: Sequence[tuple[str, tuple[float, float, float]]]) -> list[list[Any]]:
        rs: list[list[Any]] = []
        for key, (y, b, z) in keys:
            s = sw[key]
            rs.append([s * (XEA + y * Rp), s * b * Rp, s * z * Rp])
            rs.append([s * y * P2, s * b * P2, s * z * P2])
        return rs

    def printed_rows(XEA: Any, Rp: Any, P2: Any, w: Weights) -> tuple[list[list[Any]], list[list[Any]]]:
        """conn1's five Θ row pairs and conn3's two, as printed in Theorem 2 (scalars in w)."""
        pi = [[XEA + w["chi3"] * Rp, w["b"] * Rp, w["th1"] * Rp], [w["chi3"] * P2, w["b"] * P2, w["th1"] * P2],
              [Zn, w["s"] * Rp, -w["s"] * Rp], [Zn, w["s"] * P2, -w["s"] * P2],
              [Zn, w["th2"] * Rp, Zn], [Zn, w["th2"] * P2, Zn],
              [w["th3"] * Rp, Zn, -w["th3"] * Rp], [w["th3"] * P2, Zn, -w["th3"] * P2],
              [w["th4"] * Rp, Zn, Zn], [w["th4"] * P2, Zn, Zn]]
        phi = [[XEA + w["a1"] * Rp, Zn, w["a"] * Rp], [w["a1"] * P2, Zn, w["a"] * P2],
               [w["sa"] * Rp, Zn, w["sa3"] * Rp], [w["sa"] * P2, Zn, w["sa3"] * P2]]
        return pi, phi

    def build(v: Values, w: Weights) -> tuple[Blocks, Blocks]:
        """w: sqrt-weights (derived) or printed_t2_coefficients (printed). Each block must be NSD."""
        out: Blocks = {"pi": [], "omega": [], "psi": [], "jump": []}
        for p in range(m):
            XE, P2, Rp, Lam, D = common(v, p)
            XEA = XE @ A[p]
            if form == "printed":
                pi_rows, psi_rows = printed_rows(XEA, Rp, P2, w)
            else:
                pi_rows = outcome_rows(XEA, Rp, P2, w, (("clean", OUT_CLEAN), ("deceived", OUT_DECEIVED),
                                                        ("dos", OUT_DOS)))
                psi_rows = outcome_rows(XEA, Rp, P2, w, (("psi_clean", OUT_CLEAN), ("psi_deceived", OUT_DECEIVED)))
            out["pi"].append(schur(Lam, pi_rows, D))
            out["psi"].append(schur(Lam, psi_rows, D))
            P1 = v["P1"][p]
            for q in range(m):
                if q == p:
                    continue
                XqE = xi(v, q) @ Es[p]
                L = _blkdiag(XqE + XqE.T - P1, P2)
                right = _bmat([[XqE @ (A[p] if conn2_Ap else A[q]), R(v, q)], [Zn, P2]])
                out["omega"].append(_sym(_bmat([[-L, right], [right.T, -(1 + rho_u) * _blkdiag(P1, P2)]])))
                out["jump"].append(_sym(_blkdiag(P1 - mu * v["P1"][q], P2 - mu * v["P2"][q])))
        return out, {}

    def lyapunov(v: Values) -> list[Array]:
        return [np.block([[v["P1"][p], Zn], [Zn, v["P2"][p]]]) for p in range(m)]

    return LMIProblem(theorem="2-synthesis", form=form, variables=V, eps=eps, build=build,
                      normalised=V["P1"] + V["P2"], params=params, capped=V["X11"] + V["R1"], lyapunov=lyapunov)


def sqrt_weights(w: Mapping[str, float]) -> dict[str, float]:
    """The derived Theorem 2 takes √π_w (each outcome's row pair is scaled by it)."""
    return {k: math.sqrt(max(w[k], 0.0)) for k in ("clean", "deceived", "dos", "psi_clean", "psi_deceived")}


def theorem2_weights(form: str, alpha: float, beta: float, dependent: bool = False,
                     fixes: Sequence[str] = PRINTED_T2_FIXES) -> dict[str, float]:
    """The Parameter values of ``theorem2_problem(form=form)`` at (alpha_bar, beta_bar)."""
    if form == "printed":
        return printed_t2_coefficients(alpha, beta, fixes)
    return sqrt_weights(_weights(alpha, beta, dependent))


def theorem2(sc: Scenario, rho_s: float | None = None, rho_u: float | None = None, mu: float | None = None,
             alpha: float | None = None, beta: float | None = None, solver: str | None = None, tol: float = TOL,
             diagnose: bool = True, form: str = "derived", fixes: Sequence[str] = PRINTED_T2_FIXES,
             recheck: bool = True, compiled: LMIProblem | None = None) -> Result:
    """Synthesise K_p = (Ξ¹¹_p)⁻¹ R¹_p, certify the synthesis LMIs, then re-check K with Theorem 1.

    Parameters
    ----------
    form : {"derived", "printed"}
        Which synthesis LMIs (``theorem2_problem``). The re-check is Theorem 1 in the derived form (the
        exact expectation) either way: a gain that fails it is not returned.
    fixes : sequence of str
        The printed form's readings (keys of READINGS); default PRINTED_T2_FIXES.
    recheck : bool
        False: return the synthesis verdict alone (theorem "2-synthesis"), no Theorem 1 re-check.
    compiled : LMIProblem, optional
        A ``theorem2_problem`` of the same system, form, fixes and (rho_s, rho_u, mu), reused across a sweep.

    Returns
    -------
    Result
        The Theorem 1 re-check of the synthesised K (theorem "2", ``form`` as asked) with the synthesis
        LMIs' own certificate in ``synthesis``; K of shape (n_u, n_x) per mode, or None.
    """
    _check_form(sc, form)
    t0 = time.perf_counter()
    pars = _design_params(sc, rho_s, rho_u, mu, ["rho_s", "rho_u", "mu"])
    for p in range(sc.n_modes):
        if np.linalg.matrix_rank(sc.B[p]) < sc.n_u:
            raise ScenarioError(f"system.B[{p}]", "Theorem 2 needs B_p of full column rank (E_p uses (B^T B)^-1)")
    a = sc.design_rates[0] if alpha is None else alpha
    b = sc.design_rates[1] if beta is None else beta
    syn = Result(feasible=False, theorem="2-synthesis", form=form, params={**pars, "alpha_bar": a, "beta_bar": b})
    if form == "printed":
        syn.notes += [f"printed form, fixed: {READINGS[f]}" for f in fixes]
    if bounds.c_factor(b, pars["rho_s"], pars["rho_u"]) >= 1.0:
        syn.status = "not applicable: c >= 1"
        syn.notes.append(f"c = {bounds.c_factor(b, pars['rho_s'], pars['rho_u']):.4g} >= 1: Theorem 2 does not apply")
        syn.seconds = time.perf_counter() - t0
        return Result(feasible=False, theorem="2", form=form, status=syn.status, notes=list(syn.notes),
                      synthesis=syn, params=syn.params, seconds=syn.seconds)
    problem = compiled or theorem2_problem(sc.A, sc.B, pars["rho_s"], pars["rho_u"], pars["mu"], form, fixes)
    point = _run(problem, syn, theorem2_weights(form, a, b, sc.attack.dependent, fixes), solver, tol, diagnose=False)
    K = None
    vals = point if point is not None else (problem.values() if syn.status != cp.INFEASIBLE else None)
    if vals is not None:
        assert problem.lyapunov is not None
        syn.P, syn.eps = problem.lyapunov(vals), vals["eps"]
    if point is not None:
        conds = [float(np.linalg.cond(x)) for x in point["X11"]]
        if max(conds) < 1e12:
            K = np.stack([np.linalg.solve(point["X11"][p], point["R1"][p]) for p in range(sc.n_modes)])
            syn.K = list(K)
            syn.feasible = True
        else:
            syn.notes.append("Xi_p^11 numerically singular; no gain returned")
    elif vals is not None:
        syn.notes = [n for n in syn.notes if not n.startswith("solver reported")]
        syn.notes.append(f"solver reported {syn.status} but the synthesis certificate failed; no gain returned")
    if not syn.feasible and diagnose:
        problem.diagnose(syn, solver)
    syn.seconds = time.perf_counter() - t0
    if not recheck:
        return syn
    if K is None:
        return Result(feasible=False, theorem="2", form=form, status=syn.status, solver=syn.solver,
                      notes=list(syn.notes), conflicts=syn.conflicts, best_margin=syn.best_margin,
                      margins=syn.margins, synthesis=syn, params=syn.params, seconds=syn.seconds)
    chk = theorem1(sc, K=K, rho_s=pars["rho_s"], rho_u=pars["rho_u"], mu=pars["mu"], alpha=a, beta=b,
                   solver=solver, tol=tol, diagnose=diagnose)
    chk.theorem = "2"
    chk.form = form
    chk.synthesis = syn
    chk.K = list(K)
    chk.compile_seconds += syn.compile_seconds
    chk.solve_seconds += syn.solve_seconds
    if not chk.feasible:
        chk.notes.append("the synthesised K does NOT pass the Theorem 1 check; no gain returned")
        chk.K = None
    chk.seconds = time.perf_counter() - t0
    return chk


# ---------------------------------------------------------------- Theorem 3 (mixed switching)


def theorem3_problem(A: Array, B: Array, K: Array, rho_s: float, lam: float, mu: float, mu1: float, mu2: float,
                     rates: tuple[float, float], dependent: bool = False, form: str = "derived") -> LMIProblem:
    """Theorem 3's LMIs (thm4_1)-(thm4_5) in P_p ≻ 0, Q_p ⪰ I (each (n_x, n_x)) and ε; minimise ε.

    Parameters
    ----------
    A, B, K : ndarray, shapes (m, n_x, n_x), (m, n_x, n_u), (m, n_u, n_x)
    rho_s, lam, mu, mu1, mu2 : float
    rates : (float, float)
        (ᾱ, β̄), numeric (Λ_p is built from the outcome probabilities).
    form : {"derived", "printed"}
        "derived": Λ_p is the exact expectation for Strategy 1; "printed": Λ_p as printed, symmetrised.
    """
    m, n = A.shape[0], A.shape[1]
    a, b = rates
    sw = sync_weights(a, b, dependent)
    P = [cp.Variable((n, n), symmetric=True) for _ in range(m)]
    Q = [cp.Variable((n, n), symmetric=True) for _ in range(m)]
    eps = cp.Variable(nonneg=True)

    def build(v: Values, w: Weights) -> tuple[Blocks, Blocks]:
        Pv, Qv, e = v["P"], v["Q"], v["eps"]
        nsd: Blocks = {"lambda": [], "state_switch": [], "jump_PQ": []}
        psd: Blocks = {"jump_P": [], "jump_QP": []}
        for p in range(m):
            BK = B[p] @ K[p]
            if form == "printed":
                c1, c2 = (1 - a) * (1 - b), a * (1 - b)
                A_ = A[p]
                l11 = (A_.T @ Pv[p] @ A_ - Pv[p] + c1 * (A_.T @ Pv[p] @ BK + BK.T @ Pv[p] @ A_)
                       + c1 * BK.T @ Pv[p] @ BK + rho_s * Pv[p])
                l12 = c2 * A_.T @ Pv[p] @ BK
                l22 = c2 * BK.T @ Pv[p] @ BK - e * np.eye(n)
                L = _bmat([[l11, l12], [l12.T, l22]])
            else:
                L = -_blkdiag((1 - rho_s) * Pv[p], e * np.eye(n))
                for (y, _b, z), wgt in sw.items():
                    H = np.hstack([A[p] + y * BK, z * BK])
                    L = L + wgt * (H.T @ Pv[p] @ H)
            nsd["lambda"].append(_sym(L))
            for q in range(m):
                nsd["jump_PQ"].append(_sym(mu * Qv[p] - Pv[q]))
                psd["jump_QP"].append(_sym(mu2 * Qv[p] - Pv[q]))
                if q != p:
                    psd["jump_P"].append(_sym(mu1 * Pv[q] - Pv[p]))
                    nsd["state_switch"].append(_sym(A[p].T @ Qv[p] @ A[p] - Qv[p] + lam * (mu * Qv[q] - Qv[p])))
        return nsd, psd

    return LMIProblem(theorem="3", form=form, variables={"P": list(P), "Q": list(Q)}, eps=eps, build=build,
                      normalised=list(Q) + list(P), lyapunov=lambda v: list(v["P"]),
                      extra_psd=lambda v: {"Q_posdef": list(v["Q"])})


def theorem3(sc: Scenario, lam: float, mu: float, mu1: float, mu2: float, rho_s: float | None = None,
             K: Array | None = None, solver: str | None = None, tol: float = TOL, diagnose: bool = True,
             form: str = "derived") -> Result:
    """Find P_p ≻ 0, Q_p, ε for Theorem 3 with the scenario's (or given) gains; report τ_d1* and τ_d2*.

    Returns
    -------
    Result
        P, Q per mode (shape (n_x, n_x)); ``figures`` holds tau_d1_star (steps, a lower bound on the
        time-dependent dwell) and tau_d2_star (an upper bound on τ_d2).
    """
    t0 = time.perf_counter()
    for name, v, lo in (("lam", lam, 0.0), ("mu", mu, 1.0), ("mu1", mu1, 1.0), ("mu2", mu2, 1.0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)) or v < lo or (name == "lam" and v <= 0):
            raise ScenarioError(name, f"must be a number {'> 0' if name == 'lam' else '>= 1'}, got {v!r}")
    pars = _design_params(sc, rho_s, None, None, ["rho_s"])
    rs = pars["rho_s"]
    Kg = sc.K if K is None else np.asarray(K, float)
    a, b = sc.design_rates
    res = Result(feasible=False, theorem="3", form=form, K=list(Kg), spectral_radius=spectral_radii(sc.A, sc.B, Kg),
                 params={"rho_s": rs, "lam": lam, "mu": mu, "mu1": mu1, "mu2": mu2, "alpha_bar": a, "beta_bar": b})
    if mu2 < mu:
        res.notes.append(f"mu2 = {mu2} < mu = {mu}: (thm4_4) mu Q_p <= P_q <= mu2 Q_p (thm4_5) forces Q_p <= 0, "
                         f"so Q_p > 0 is impossible")
    problem = theorem3_problem(sc.A, sc.B, Kg, rs, lam, mu, mu1, mu2, (a, b), sc.attack.dependent, form)
    point = _run(problem, res, {}, solver, tol, diagnose=False)
    vals = point if point is not None else (problem.values() if res.status != cp.INFEASIBLE else None)
    if vals is not None:
        res.P, res.Q, res.eps = vals["P"], vals["Q"], vals["eps"]
    if point is not None:
        res.feasible = True
        res.figures = {
            "tau_d1_star": max(-math.log(mu1) / math.log(1 - rs), -math.log(mu2) / math.log(1 - rs)),
            "tau_d2_star": math.log(mu) / math.log(1 + lam),
            "tau_d_star": None, "psi": None, "ell": None, "c": None, "mu_bar": None,
        }
    elif diagnose:
        problem.diagnose(res, solver)
    res.seconds = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------- dispatch and sweeps


def design(sc: Scenario, theorem: int = 1, corollary: int | None = None, **kw: Any) -> Result:
    """Dispatch to theorem1 (or a corollary), theorem2 or theorem3; drops keywords that theorem does not take."""
    if corollary is not None:
        if corollary not in (1, 2, 3):
            raise ScenarioError("corollary", f"must be 1, 2 or 3, got {corollary}")
        kw.pop("lam", None), kw.pop("mu1", None), kw.pop("mu2", None)
        return theorem1(sc, variant=f"cor{corollary}", **kw)
    if theorem == 1:
        kw.pop("lam", None), kw.pop("mu1", None), kw.pop("mu2", None)
        return theorem1(sc, **kw)
    if theorem == 2:
        kw.pop("lam", None), kw.pop("mu1", None), kw.pop("mu2", None)
        return theorem2(sc, **kw)
    if theorem == 3:
        kw.pop("rho_u", None)
        return theorem3(sc, **kw)
    raise ScenarioError("theorem", f"must be 1, 2 or 3, got {theorem}")


def sweep(sc: Scenario, param: str, values: Sequence[float], theorem: int = 1, form: str = "derived",
          solver: str | None = None, progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """psi and ell against alpha_bar, beta_bar or the deception bound (paper Tables 1-3).

    Theorem 1: one compiled problem, rates enter as cvxpy Parameters (DPP), so only the first point
    compiles. gamma does not enter any LMI, so a gamma sweep solves once and rescales psi.
    Theorem 2: one compiled synthesis problem (either form), one solve per point, each re-checked by
    Theorem 1.
    """
    if param not in ("alpha", "beta", "gamma"):
        raise ScenarioError("param", f"must be alpha, beta or gamma, got {param!r}")
    pars = _design_params(sc, None, None, None, ["rho_s", "rho_u", "mu"])
    rows: list[dict[str, Any]] = []
    modes = list(range(sc.n_modes))
    compiled = None
    cache: Result | None = None
    points = []
    for v in values:  # every value checked before the first solve
        a, b = sc.design_rates
        if param == "alpha":
            a = v
        elif param == "beta":
            b = v
        if not (0.0 <= a <= 1.0 and 0.0 <= b <= 1.0) or (param == "gamma" and v < 0):
            raise ScenarioError(param, f"value {v} out of range")
        if sc.attack.dependent and a + b > 1.0:
            raise ScenarioError(param, f"dependent attacks need alpha + beta <= 1 (value {v})")
        points.append((v, a, b))
    for i, (v, a, b) in enumerate(points):
        if theorem == 2:
            if compiled is None:
                compiled = theorem2_problem(sc.A, sc.B, pars["rho_s"], pars["rho_u"], pars["mu"], form)
            r = theorem2(sc, alpha=a, beta=b, solver=solver, diagnose=False, form=form, compiled=compiled)
        elif param == "gamma" and cache is not None:
            r = cache
        else:
            if compiled is None and form == "derived":
                compiled = theorem1_problem(sc.A, sc.B, sc.K, modes, "thm1", form, pars["rho_s"], pars["rho_u"],
                                            pars["mu"])
            r = theorem1(sc, alpha=a, beta=b, form=form, solver=solver, diagnose=False, compiled=compiled)
            if param == "gamma":
                cache = r
        row: dict[str, Any] = {param: v, "feasible": r.feasible, "eps": r.eps, "psi": None, "ell": None,
                               "tau_d_star": None, "seconds": r.seconds,
                               "compile_seconds": r.compile_seconds, "solve_seconds": r.solve_seconds}
        if r.feasible and r.P is not None:
            g = v if param == "gamma" else sc.attack.bound
            if param == "gamma" and sc.attack.bound_form == "gamma_squared":
                g = v**2
            fig = _figures_t1("thm1", sc, pars, b, r.eps, r.P, modes, gamma=g)
            row.update(psi=fig["psi"], ell=fig["ell"], tau_d_star=fig["tau_d_star"])
        if theorem == 2 and r.K is not None:  # the synthesised gains the row's figures are for
            row["K"] = np.asarray(r.K).tolist()
        rows.append(row)
        if progress:
            progress(i + 1, len(values))
    return rows
