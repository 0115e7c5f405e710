"""The paper's LMI conditions (Theorems 1-3, Corollaries 1-3) in cvxpy, with numpy certificates.

Everything acts on xtilde = [x; xbar(k-1)] (2 n_x) and xi = [xtilde; x_a] (3 n_x). The
"derived" form builds every expectation exactly from the closed loop, by enumerating the
distinct (alpha, beta) outcomes; the "printed" form reproduces the paper's matrices, typos
included, for comparison. See docs/DESIGN_NOTES.md for the derivations.

A solver status is never trusted on its own: every returned point is re-checked in numpy
(largest eigenvalue of each block, smallest of each P) against a stated tolerance.
No rclpy here.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from rsw_core import bounds
from rsw_core.bounds import alpha_given_delivery
from rsw_core.linalg import Array
from rsw_core.scenario import Scenario, ScenarioError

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
    return [float(max(abs(np.linalg.eigvals(A[p] + B[p] @ K[p])))) for p in range(A.shape[0])]


# ---------------------------------------------------------------- generic helpers


def _is_expr(x: Any) -> bool:
    return isinstance(x, cp.Expression)


def _bmat(rows: list[list[Any]]) -> Any:
    if any(_is_expr(b) for r in rows for b in r):
        return cp.bmat(rows)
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


# ---------------------------------------------------------------- results


@dataclass
class Result:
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
    conflicts: list[str] = field(default_factory=list)
    best_margin: float | None = None
    notes: list[str] = field(default_factory=list)
    spectral_radius: list[float] = field(default_factory=list)
    synthesis: Result | None = None  # Theorem 2: the synthesis LMIs' own certificate
    params: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def mats(ms: list[Array] | None) -> list[Any] | None:
            return None if ms is None else [np.asarray(m).tolist() for m in ms]

        out: dict[str, Any] = {
            "feasible": self.feasible, "theorem": self.theorem, "form": self.form,
            "K": mats(self.K), "eps": self.eps, "P": mats(self.P),
        }
        if self.Q is not None:
            out["Q"] = mats(self.Q)
        out.update({k: v for k, v in self.figures.items()})
        out.update({
            "margins": self.margins, "tol_abs": self.tol_abs, "certified": self.certified,
            "solver": self.solver, "status": self.status, "seconds": self.seconds,
            "conflicts": self.conflicts, "best_margin": self.best_margin, "notes": self.notes,
            "spectral_radius": self.spectral_radius, "params": self.params,
        })
        if self.synthesis is not None:
            out["synthesis"] = self.synthesis.to_json()
        return out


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
                prob.solve(solver=name, **kwargs)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            last = f"{name} error: {exc}"
            continue
        last = str(prob.status)
        if prob.status in (cp.OPTIMAL, cp.INFEASIBLE, cp.OPTIMAL_INACCURATE):
            return name, last
    return order[-1], last


def _check(blocks: dict[str, list[Any]], Pmats: Sequence[Array], eps: float | None,
           pos: dict[str, list[Any]] | None, tol: float) -> tuple[dict[str, float], float, bool]:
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
    if vals["rho_s"] is not None and not 0.0 < vals["rho_s"] < 1.0:
        raise ScenarioError("design.rho_s", f"must be in (0, 1), got {vals['rho_s']}")
    return {k: float(v) for k, v in vals.items() if v is not None}


# ---------------------------------------------------------------- Theorem 1 and corollaries


@dataclass
class _T1:
    """A compiled Theorem-1-family problem; weights are cvxpy Parameters (DPP) for sweeps."""

    prob: cp.Problem
    P: list[cp.Variable]
    eps: cp.Variable | None
    w: dict[str, cp.Parameter]
    build: Callable[[list[Any], Any, dict[str, Any]], dict[str, list[Any]]]
    pos: Callable[[list[Any]], dict[str, list[Any]]]
    groups: list[str]
    modes: list[int]


def _t1_blocks(A: Array, B: Array, K: Array, modes: list[int], variant: str, form: str, rho_s: float,
               rho_u: float, mu: float) -> tuple[Callable[..., dict[str, list[Any]]], Callable[..., Any]]:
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

    def pi_derived(p: int, Pp: Any, eps: Any, w: dict[str, Any]) -> Any:
        tot = 0
        for key, o in (("clean", OUT_CLEAN), ("deceived", OUT_DECEIVED), ("dos", OUT_DOS)):
            H = maps[p][o][:, :cols]
            tot = tot + w[key] * (H.T @ Pp @ H)
        return tot - rhs(Pp, eps)

    def pi_printed(p: int, Pp: Any, eps: Any, w: dict[str, Any]) -> Any:
        a, b = w["a"], w["b"]
        BK = B[p] @ K[p]
        Id, Z = np.eye(n), np.zeros((n, n))
        chi3 = (1 - a) * (1 - b)
        A1 = np.block([[A[p] + chi3 * BK, b * BK], [chi3 * Id, b * Id]])
        A2 = np.block([[Z, BK], [Z, Id]])
        A3 = np.block([[BK, Z], [Id, Z]])
        A4 = np.vstack([BK, Id])
        at, bt = a * (1 - a), b * (1 - b)
        q = lambda X, Y: X.T @ Pp @ Y  # noqa: E731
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

    def psi_derived(p: int, Pp: Any, eps: Any, w: dict[str, Any]) -> Any:
        tot = 0
        for key, o in (("psi_clean", OUT_CLEAN), ("psi_deceived", OUT_DECEIVED)):
            H = maps[p][o][:, :cols]
            tot = tot + w[key] * (H.T @ Pp @ H)
        return tot - rhs(Pp, eps)

    def build(P: list[Any], eps: Any, w: dict[str, Any]) -> dict[str, list[Any]]:
        Pm = dict(zip(modes, P, strict=True))
        pi = pi_printed if form == "printed" else pi_derived
        out: dict[str, list[Any]] = {"pi": [_sym(pi(p, Pm[p], eps, w)) for p in modes]}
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

    def pos(P: list[Any]) -> dict[str, list[Any]]:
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


def compile_t1(A: Array, B: Array, K: Array, modes: list[int], variant: str = "thm1", form: str = "derived",
               rho_s: float = 0.1, rho_u: float = 0.3, mu: float = 1.1,
               drop: Sequence[str] = (), relax: bool = False, fixed: dict[str, float] | None = None) -> _T1:
    """Build the Theorem 1 (or corollary) problem: P_p >= I, minimise eps (or relaxation t)."""
    n = A.shape[1]
    build, pos = _t1_blocks(A, B, K, modes, variant, form, rho_s, rho_u, mu)
    P = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"P{p + 1}") for p in modes]
    eps = cp.Variable(nonneg=True, name="eps") if variant != "cor2" else None
    w = {k: cp.Parameter(nonneg=True, name=k) for k in ("clean", "deceived", "dos", "psi_clean", "psi_deceived",
                                                          "a", "b")}
    # The printed form multiplies rates together (not DPP): it is built with numeric rates.
    if form == "printed" and fixed is None:
        raise ValueError("the printed form needs fixed rates")
    wb: dict[str, Any] = dict(w)
    if form == "printed":
        wb.update({k: fixed[k] for k in ("a", "b")})  # type: ignore[index]
    blocks = build(P, eps, wb)
    groups = list(blocks)
    cons = [Pp >> np.eye(2 * n) for Pp in P]
    t = cp.Variable(name="t") if relax else None
    for g, mats in blocks.items():
        if g in drop:
            continue
        for M in mats:
            k = M.shape[0]
            cons.append(M << (t * np.eye(k) if t is not None else 0))
    if relax:
        cons += [Pp << P_CAP * np.eye(2 * n) for Pp in P]
        if eps is not None:
            cons.append(eps <= P_CAP)
        obj = cp.Minimize(t)
    else:
        obj = cp.Minimize(eps) if eps is not None else cp.Minimize(0)
    return _T1(cp.Problem(obj, cons), P, eps, w, build, pos, groups, modes)


def _set_weights(t1: _T1, vals: dict[str, float]) -> None:
    for k, par in t1.w.items():
        par.value = vals[k]


def _theorem_label(variant: str) -> str:
    return {"thm1": "1", "cor1": "corollary1", "cor2": "corollary2", "cor3": "corollary3"}[variant]


def _figures_t1(variant: str, sc: Scenario, pars: dict[str, float], beta: float, eps: float | None,
                P: list[Array], modes: list[int], gamma: float | None = None) -> dict[str, float | None]:
    """c, mu_bar, tau_d*, psi, ell for the certified point (bounds.py formulas)."""
    rho_s, rho_u, mu = pars["rho_s"], pars.get("rho_u"), pars.get("mu")
    g = sc.attack.bound if gamma is None else gamma
    x0t = np.concatenate([sc.x0, sc.xbar0])
    mode0 = sc.switching.initial_mode
    Pfull = P
    idx0 = modes.index(mode0 - 1) if (mode0 - 1) in modes else 0
    e = 0.0 if eps is None else eps
    fig: dict[str, float | None] = {"c": None, "mu_bar": None, "tau_d_star": None, "psi": None, "ell": None}
    if variant == "cor1":
        fig["mu_bar"] = 1.0
    elif variant == "cor3":
        fig["mu_bar"] = float(mu)
        fig["tau_d_star"] = -math.log(mu) / math.log(1 - rho_s)
    else:
        fig["c"] = bounds.c_factor(beta, rho_s, rho_u)
        fig["mu_bar"] = bounds.mu_bar(mu, beta, rho_s, rho_u)
        fig["tau_d_star"] = bounds.tau_d_star(mu, beta, rho_s, rho_u)
    mb = float(fig["mu_bar"])  # type: ignore[arg-type]
    fig["psi"] = bounds.psi(mb, e, g, rho_s, Pfull)
    fig["ell"] = bounds.ell(mb, e, g, rho_s, Pfull, x0t, idx0 + 1)
    return fig


def theorem1(sc: Scenario, K: Array | None = None, variant: str = "thm1", form: str = "derived",
             rho_s: float | None = None, rho_u: float | None = None, mu: float | None = None,
             alpha: float | None = None, beta: float | None = None, solver: str | None = None,
             tol: float = TOL, diagnose: bool = True, compiled: _T1 | None = None) -> Result:
    """Check Theorem 1 (or Corollary 1-3) for gains K (default: the scenario's)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}")
    if form not in FORMS:
        raise ScenarioError("form", f"must be one of {', '.join(FORMS)}; got {form!r}")
    if form == "printed" and sc.attack.dependent:
        raise ScenarioError("attack.dependent", "the printed form assumes independent attacks; use form derived")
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
    t1 = compiled or compile_t1(sc.A, sc.B, Kg, modes, variant, form, pars["rho_s"], pars.get("rho_u", 0.0),
                                pars.get("mu", 1.0), fixed=wv)
    _set_weights(t1, wv)
    res.solver, res.status = _solve(t1.prob, solver)
    if t1.P[0].value is not None and res.status != cp.INFEASIBLE:
        Pv = [np.asarray(p.value) for p in t1.P]
        ev = float(t1.eps.value) if t1.eps is not None else None
        blocks = t1.build(Pv, ev if ev is not None else 0.0, wv)
        res.margins, res.tol_abs, res.certified = _check(blocks, Pv, ev, None, tol)
        res.P, res.eps = Pv, ev
        if res.certified:
            res.feasible = True
            res.figures = _figures_t1(variant, sc, pars, b, ev, Pv, modes)
        else:
            res.notes.append(f"solver reported {res.status} but the numpy certificate failed "
                             f"(tolerance {res.tol_abs:.3g}); treated as infeasible")
    if not res.feasible:
        res.K = None  # never hand back a gain from an infeasible problem
        if diagnose:
            _diagnose(res, lambda drop, relax: compile_t1(sc.A, sc.B, Kg, modes, variant, form, pars["rho_s"],
                                                         pars.get("rho_u", 0.0), pars.get("mu", 1.0), drop, relax,
                                                         fixed=wv),
                      t1.groups, wv, solver)
    res.seconds = time.perf_counter() - t0
    return res


def _diagnose(res: Result, make: Callable[[Sequence[str], bool], Any], groups: list[str], wv: dict[str, float] | None,
              solver: str | None) -> None:
    """Drop each constraint group in turn; record which drops restore feasibility; best margin t*."""
    for g in groups:
        prob = make([g], False)
        if wv is not None:
            _set_weights(prob, wv)
        _, st = _solve(prob.prob, solver)
        if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            res.conflicts.append(g)
    alone_bad = []
    for g in groups:  # is a group infeasible on its own (with P >= I)?
        prob = make([x for x in groups if x != g], False)
        if wv is not None:
            _set_weights(prob, wv)
        _, st = _solve(prob.prob, solver)
        if st not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            alone_bad.append(g)
            res.notes.append(f"group {g} is infeasible on its own")
    if len(groups) > 2 and not alone_bad:  # which pairs of groups conflict (all other groups dropped)
        for i, g in enumerate(groups):
            for h in groups[i + 1:]:
                prob = make([x for x in groups if x not in (g, h)], False)
                if wv is not None:
                    _set_weights(prob, wv)
                _, st = _solve(prob.prob, solver)
                if st not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                    res.notes.append(f"groups {g} and {h} conflict on their own")
    relaxed = make([], True)
    if wv is not None:
        _set_weights(relaxed, wv)
    _, st = _solve(relaxed.prob, solver)
    if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and relaxed.prob.value is not None:
        res.best_margin = -float(relaxed.prob.value)
    res.notes.append("infeasible: " + (f"dropping any one of {res.conflicts} restores feasibility" if res.conflicts
                                       else "no single constraint group's removal restores feasibility"))


# ---------------------------------------------------------------- Theorem 2 (synthesis)


def _E(B: Array) -> Array:
    """E_p = [B (B^T B)^{-1}, B_perp]^T, so that E_p B_p = [I; 0]."""
    n, nu = B.shape
    left = B @ np.linalg.inv(B.T @ B)
    if nu == n:
        return left.T
    u, _, _ = np.linalg.svd(B)
    perp = u[:, nu:]
    return np.hstack([left, perp]).T


@dataclass
class _T2:
    prob: cp.Problem
    vars: dict[str, Any]
    w: dict[str, cp.Parameter]
    build: Callable[[dict[str, Any], dict[str, Any]], dict[str, list[Any]]]
    groups: list[str]


def compile_t2(A: Array, B: Array, rho_s: float, rho_u: float, mu: float, drop: Sequence[str] = (),
               relax: bool = False) -> _T2:
    m, n, nu = A.shape[0], A.shape[1], B.shape[2]
    Es = [_E(B[p]) for p in range(m)]
    V: dict[str, Any] = {"P1": [cp.Variable((n, n), symmetric=True, name=f"P1_{p + 1}") for p in range(m)],
                         "P2": [cp.Variable((n, n), symmetric=True, name=f"P2_{p + 1}") for p in range(m)],
                         "X11": [cp.Variable((nu, nu), name=f"Xi11_{p + 1}") for p in range(m)],
                         "X12": [cp.Variable((nu, n - nu), name=f"Xi12_{p + 1}") if n > nu else None
                                 for p in range(m)],
                         "X22": [cp.Variable((n - nu, n - nu), name=f"Xi22_{p + 1}") if n > nu else None
                                 for p in range(m)],
                         "R1": [cp.Variable((nu, n), name=f"R1_{p + 1}") for p in range(m)],
                         "eps": cp.Variable(nonneg=True, name="eps")}
    w = {k: cp.Parameter(nonneg=True, name="s" + k) for k in ("clean", "deceived", "dos", "psi_clean", "psi_deceived")}

    def xi(v: dict[str, Any], p: int) -> Any:
        if n == nu:
            return v["X11"][p]
        return _bmat([[v["X11"][p], v["X12"][p]], [np.zeros((n - nu, nu)), v["X22"][p]]])

    def R(v: dict[str, Any], p: int) -> Any:
        return v["R1"][p] if n == nu else _bmat([[v["R1"][p]], [np.zeros((n - nu, n))]])

    def build(v: dict[str, Any], sw: dict[str, Any]) -> dict[str, list[Any]]:
        """sw holds sqrt-weights. Each block must be NSD."""
        Zn = np.zeros((n, n))
        out: dict[str, list[Any]] = {"pi": [], "omega": [], "psi": [], "jump": []}
        for p in range(m):
            XE = xi(v, p) @ Es[p]
            P1, P2, Rp, eps = v["P1"][p], v["P2"][p], R(v, p), v["eps"]
            Lam = _blkdiag(XE + XE.T - P1, P2)
            XEA = XE @ A[p]
            D = _blkdiag((1 - rho_s) * P1, (1 - rho_s) * P2, eps * np.eye(n))

            def rows(keys: Sequence[tuple[str, tuple[float, float, float]]], XEA: Any = XEA, Rp: Any = Rp,
                     P2: Any = P2) -> list[list[Any]]:
                rs = []
                for key, (y, b, z) in keys:
                    s = sw[key]
                    rs.append([s * (XEA + y * Rp), s * b * Rp, s * z * Rp])
                    rs.append([s * y * P2, s * b * P2, s * z * P2])
                return rs

            for group, keys in (("pi", (("clean", OUT_CLEAN), ("deceived", OUT_DECEIVED), ("dos", OUT_DOS))),
                                ("psi", (("psi_clean", OUT_CLEAN), ("psi_deceived", OUT_DECEIVED)))):
                rs = rows(keys)
                k = len(keys)
                top = _blkdiag(*([-Lam] * k))
                right = _bmat(rs)
                out[group].append(_sym(_bmat([[top, right], [right.T, -D]])))
            for q in range(m):
                if q == p:
                    continue
                XqE = xi(v, q) @ Es[p]
                L = _blkdiag(XqE + XqE.T - P1, P2)
                right = _bmat([[XqE @ A[p], R(v, q)], [Zn, P2]])
                out["omega"].append(_sym(_bmat([[-L, right], [right.T, -(1 + rho_u) * _blkdiag(P1, P2)]])))
                out["jump"].append(_sym(_blkdiag(P1 - mu * v["P1"][q], P2 - mu * v["P2"][q])))
        return out

    blocks = build(V, w)
    groups = [g for g in blocks if blocks[g]]
    cons = [x >> np.eye(n) for x in V["P1"] + V["P2"]]
    t = cp.Variable(name="t") if relax else None
    for g, mats in blocks.items():
        if g in drop:
            continue
        for M in mats:
            cons.append(M << (t * np.eye(M.shape[0]) if t is not None else 0))
    if relax:
        cons += [x << P_CAP * np.eye(n) for x in V["P1"] + V["P2"]] + [V["eps"] <= P_CAP]
        cons += [cp.norm(x, "fro") <= P_CAP for x in V["X11"] + V["R1"]]
        obj = cp.Minimize(t)
    else:
        obj = cp.Minimize(V["eps"])
    return _T2(cp.Problem(obj, cons), V, w, build, groups)


def _set_t2(t2: _T2, wv: dict[str, float]) -> None:
    for k, par in t2.w.items():
        par.value = math.sqrt(max(wv[k], 0.0))


def theorem2(sc: Scenario, rho_s: float | None = None, rho_u: float | None = None, mu: float | None = None,
             alpha: float | None = None, beta: float | None = None, solver: str | None = None, tol: float = TOL,
             diagnose: bool = True, form: str = "derived") -> Result:
    """Synthesise K_p = (Xi_p^11)^{-1} R_p^1, certify the synthesis LMIs, then re-check with Theorem 1."""
    if form != "derived":
        raise ScenarioError("form", "Theorem 2 is implemented in the derived form only (the printed Pi~/Phi~ have "
                                    "sign and index typos; see DESIGN_NOTES.md)")
    t0 = time.perf_counter()
    pars = _design_params(sc, rho_s, rho_u, mu, ["rho_s", "rho_u", "mu"])
    for p in range(sc.n_modes):
        if np.linalg.matrix_rank(sc.B[p]) < sc.n_u:
            raise ScenarioError(f"system.B[{p}]", "Theorem 2 needs B_p of full column rank (E_p uses (B^T B)^-1)")
    a = sc.design_rates[0] if alpha is None else alpha
    b = sc.design_rates[1] if beta is None else beta
    syn = Result(feasible=False, theorem="2-synthesis", form=form, params={**pars, "alpha_bar": a, "beta_bar": b})
    if bounds.c_factor(b, pars["rho_s"], pars["rho_u"]) >= 1.0:
        syn.status = "not applicable: c >= 1"
        syn.notes.append(f"c = {bounds.c_factor(b, pars['rho_s'], pars['rho_u']):.4g} >= 1: Theorem 2 does not apply")
        syn.seconds = time.perf_counter() - t0
        out = Result(feasible=False, theorem="2", form=form, status=syn.status, notes=list(syn.notes),
                     synthesis=syn, params=syn.params, seconds=syn.seconds)
        return out
    wv = _weights(a, b, sc.attack.dependent)
    t2 = compile_t2(sc.A, sc.B, pars["rho_s"], pars["rho_u"], pars["mu"])
    _set_t2(t2, wv)
    syn.solver, syn.status = _solve(t2.prob, solver)
    K = None
    if t2.vars["P1"][0].value is not None and syn.status != cp.INFEASIBLE:
        num = {k: ([None if x is None else np.asarray(x.value) for x in val] if isinstance(val, list)
                   else float(val.value)) for k, val in t2.vars.items()}
        swv = {k: math.sqrt(max(wv[k], 0.0)) for k in t2.w}
        blocks = t2.build(num, swv)
        Pbd = [np.block([[num["P1"][p], np.zeros((sc.n_x, sc.n_x))], [np.zeros((sc.n_x, sc.n_x)), num["P2"][p]]])
               for p in range(sc.n_modes)]
        syn.margins, syn.tol_abs, syn.certified = _check(blocks, Pbd, num["eps"], None, tol)
        syn.P, syn.eps = Pbd, num["eps"]
        conds = [float(np.linalg.cond(x)) for x in num["X11"]]
        if syn.certified and max(conds) < 1e12:
            K = np.stack([np.linalg.solve(num["X11"][p], num["R1"][p]) for p in range(sc.n_modes)])
            syn.K = list(K)
            syn.feasible = True
        elif syn.certified:
            syn.notes.append("Xi_p^11 numerically singular; no gain returned")
        else:
            syn.notes.append(f"solver reported {syn.status} but the synthesis certificate failed; no gain returned")
    if not syn.feasible and diagnose:
        def make(drop: Sequence[str], relax: bool) -> Any:
            t = compile_t2(sc.A, sc.B, pars["rho_s"], pars["rho_u"], pars["mu"], drop, relax)
            _set_t2(t, wv)
            return _Wrap(t.prob)
        _diagnose(syn, make, t2.groups, None, solver)
    syn.seconds = time.perf_counter() - t0
    if K is None:
        out = Result(feasible=False, theorem="2", form=form, status=syn.status, solver=syn.solver,
                     notes=list(syn.notes), conflicts=syn.conflicts, best_margin=syn.best_margin,
                     margins=syn.margins, synthesis=syn, params=syn.params, seconds=syn.seconds)
        return out
    chk = theorem1(sc, K=K, rho_s=pars["rho_s"], rho_u=pars["rho_u"], mu=pars["mu"], alpha=a, beta=b,
                   solver=solver, tol=tol, diagnose=diagnose)
    chk.theorem = "2"
    chk.synthesis = syn
    chk.K = list(K)
    if not chk.feasible:
        chk.notes.append("the synthesised K does NOT pass the Theorem 1 check; no gain returned")
        chk.K = None
    chk.seconds = time.perf_counter() - t0
    return chk


@dataclass
class _Wrap:
    prob: cp.Problem


# ---------------------------------------------------------------- Theorem 3 (mixed switching)


def theorem3(sc: Scenario, lam: float, mu: float, mu1: float, mu2: float, rho_s: float | None = None,
             K: Array | None = None, solver: str | None = None, tol: float = TOL, diagnose: bool = True,
             form: str = "derived") -> Result:
    """Find P_p > 0, Q_p, eps for Theorem 3; report tau_d1* and tau_d2*."""
    t0 = time.perf_counter()
    for name, v, lo in (("lam", lam, 0.0), ("mu", mu, 1.0), ("mu1", mu1, 1.0), ("mu2", mu2, 1.0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)) or v < lo or (name == "lam" and v <= 0):
            raise ScenarioError(name, f"must be a number {'> 0' if name == 'lam' else '>= 1'}, got {v!r}")
    pars = _design_params(sc, rho_s, None, None, ["rho_s"])
    rs = pars["rho_s"]
    Kg = sc.K if K is None else np.asarray(K, float)
    m, n = sc.n_modes, sc.n_x
    a, b = sc.design_rates
    sw = sync_weights(a, b, sc.attack.dependent)
    res = Result(feasible=False, theorem="3", form=form, K=list(Kg), spectral_radius=spectral_radii(sc.A, sc.B, Kg),
                 params={"rho_s": rs, "lam": lam, "mu": mu, "mu1": mu1, "mu2": mu2, "alpha_bar": a, "beta_bar": b})
    if mu2 < mu:
        res.notes.append(f"mu2 = {mu2} < mu = {mu}: (thm4_4) mu Q_p <= P_q <= mu2 Q_p (thm4_5) forces Q_p <= 0, "
                         f"so Q_p > 0 is impossible")

    def build(P: list[Any], Q: list[Any], eps: Any) -> tuple[dict[str, list[Any]], dict[str, list[Any]]]:
        nsd: dict[str, list[Any]] = {"lambda": [], "state_switch": [], "jump_PQ": []}
        psd: dict[str, list[Any]] = {"jump_P": [], "jump_QP": []}
        for p in range(m):
            BK = sc.B[p] @ Kg[p]
            if form == "printed":
                c1, c2 = (1 - a) * (1 - b), a * (1 - b)
                A_ = sc.A[p]
                l11 = (A_.T @ P[p] @ A_ - P[p] + c1 * (A_.T @ P[p] @ BK + BK.T @ P[p] @ A_)
                       + c1 * BK.T @ P[p] @ BK + rs * P[p])
                l12 = c2 * A_.T @ P[p] @ BK
                l22 = c2 * BK.T @ P[p] @ BK - eps * np.eye(n)
                L = _bmat([[l11, l12], [l12.T, l22]])
            else:
                L = -_blkdiag((1 - rs) * P[p], eps * np.eye(n))
                for (y, _b, z), wgt in sw.items():
                    H = np.hstack([sc.A[p] + y * BK, z * BK])
                    L = L + wgt * (H.T @ P[p] @ H)
            nsd["lambda"].append(_sym(L))
            for q in range(m):
                nsd["jump_PQ"].append(_sym(mu * Q[p] - P[q]))
                psd["jump_QP"].append(_sym(mu2 * Q[p] - P[q]))
                if q != p:
                    psd["jump_P"].append(_sym(mu1 * P[q] - P[p]))
                    nsd["state_switch"].append(_sym(sc.A[p].T @ Q[p] @ sc.A[p] - Q[p] + lam * (mu * Q[q] - Q[p])))
        return nsd, psd

    def make(drop: Sequence[str], relax: bool) -> _Wrap:
        P = [cp.Variable((n, n), symmetric=True) for _ in range(m)]
        Q = [cp.Variable((n, n), symmetric=True) for _ in range(m)]
        eps = cp.Variable(nonneg=True)
        nsd, psd = build(P, Q, eps)
        t = cp.Variable() if relax else None
        cons = [q >> np.eye(n) for q in Q] + [p >> np.eye(n) for p in P]
        for g, mats in nsd.items():
            if g not in drop:
                cons += [M << (t * np.eye(M.shape[0]) if t is not None else 0) for M in mats]
        for g, mats in psd.items():
            if g not in drop:
                cons += [M >> (-t * np.eye(M.shape[0]) if t is not None else 0) for M in mats]
        if relax:
            cons += [x << P_CAP * np.eye(n) for x in P + Q] + [eps <= P_CAP]
        w = _Wrap(cp.Problem(cp.Minimize(t if relax else eps), cons))
        w.P, w.Q, w.eps = P, Q, eps  # type: ignore[attr-defined]
        return w

    main = make([], False)
    res.solver, res.status = _solve(main.prob, solver)
    Pv = main.P  # type: ignore[attr-defined]
    if Pv[0].value is not None and res.status != cp.INFEASIBLE:
        P = [np.asarray(x.value) for x in Pv]
        Q = [np.asarray(x.value) for x in main.Q]  # type: ignore[attr-defined]
        e = float(main.eps.value)  # type: ignore[attr-defined]
        nsd, psd = build(P, Q, e)
        psd["Q_posdef"] = list(Q)
        res.margins, res.tol_abs, res.certified = _check(nsd, P, e, psd, tol)
        res.P, res.Q, res.eps = P, Q, e
        res.feasible = res.certified
        if not res.certified:
            res.notes.append(f"solver reported {res.status} but the numpy certificate failed; treated as infeasible")
    if res.feasible:
        res.figures = {
            "tau_d1_star": max(-math.log(mu1) / math.log(1 - rs), -math.log(mu2) / math.log(1 - rs)),
            "tau_d2_star": math.log(mu) / math.log(1 + lam),
            "tau_d_star": None, "psi": None, "ell": None, "c": None, "mu_bar": None,
        }
    elif diagnose:
        _diagnose(res, make, ["lambda", "state_switch", "jump_PQ", "jump_P", "jump_QP"], None, solver)
    res.seconds = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------- dispatch and sweeps


def design(sc: Scenario, theorem: int = 1, corollary: int | None = None, **kw: Any) -> Result:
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
    Theorem 2: one synthesis per point (each re-checked by Theorem 1).
    """
    if param not in ("alpha", "beta", "gamma"):
        raise ScenarioError("param", f"must be alpha, beta or gamma, got {param!r}")
    pars = _design_params(sc, None, None, None, ["rho_s", "rho_u", "mu"])
    rows: list[dict[str, Any]] = []
    modes = list(range(sc.n_modes))
    compiled = None
    cache: Result | None = None
    for i, v in enumerate(values):
        a, b = sc.design_rates
        if param == "alpha":
            a = v
        elif param == "beta":
            b = v
        if not (0.0 <= a <= 1.0 and 0.0 <= b <= 1.0) or (param == "gamma" and v < 0):
            raise ScenarioError(param, f"value {v} out of range")
        if sc.attack.dependent and a + b > 1.0:
            raise ScenarioError(param, f"dependent attacks need alpha + beta <= 1 (value {v})")
        if theorem == 2:
            r = theorem2(sc, alpha=a, beta=b, solver=solver, diagnose=False)
        elif param == "gamma" and cache is not None:
            r = cache
        else:
            if compiled is None and form == "derived":
                compiled = compile_t1(sc.A, sc.B, sc.K, modes, "thm1", form, pars["rho_s"], pars["rho_u"], pars["mu"])
            r = theorem1(sc, alpha=a, beta=b, form=form, solver=solver, diagnose=False, compiled=compiled)
            if param == "gamma":
                cache = r
        row: dict[str, Any] = {param: v, "feasible": r.feasible, "eps": r.eps, "psi": None, "ell": None,
                               "tau_d_star": None, "seconds": r.seconds}
        if r.feasible and r.P is not None:
            g = v if param == "gamma" else sc.attack.bound
            if param == "gamma" and sc.attack.bound_form == "gamma_squared":
                g = v**2
            fig = _figures_t1("thm1", sc, pars, b, r.eps, r.P, modes, gamma=g)
            row.update(psi=fig["psi"], ell=fig["ell"], tau_d_star=fig["tau_d_star"])
        rows.append(row)
        if progress:
            progress(i + 1, len(values))
    return rows
