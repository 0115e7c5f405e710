"""Exact mean-square analysis of eq. (3): E[x(k)] and E||x(k)||^2 without Monte Carlo.

Under the paper's assumptions (Bernoulli attacks drawn independently of everything else, a
state-free false-data generator, a time-dependent switching signal) the attacked loop is a Markov
jump linear system. Its state is z(k) = [x(k); xbar(k-1)] (what the controller holds before step
k's packet), its jump state j(k) = (sigma_bar(k-1), extra), where `extra` is what the channel or the
switching remembers: the Gilbert-Elliott channel's last drop, and under random dwell the plant mode
and the age of its interval. With zhat = [z; 1] (size d = 2 n_x + 1), one step of eq. (3) in plant
mode p = sigma(k), from held mode q, is one of

    drop       (prob b):               zhat' = [[A_p, B_p K_q, 0], [0, I, 0], [0, 0, 1]] zhat,    j' keeps q
    true data  (prob (1-b)(1-a')):     zhat' = [[A_p + B_p K_p, 0, 0], [I, 0, 0], [0, 0, 1]] zhat, j' has p
    false data (prob (1-b) a'):        zhat' = [[A_p, 0, B_p K_p m], [0, 0, m], [0, 0, 1]] zhat
                                               + [B_p K_p; I; 0] (x_a - m),                        j' has p

with m = E[x_a], a' = P(deception | delivered) (alpha_bar; alpha_bar/(1-beta_bar) for dependent
attacks) and b the drop probability (beta_bar; the Gilbert-Elliott chain's entry or stay probability).
x_a - m has zero mean and covariance C, independent of zhat, so Z_j(k) = E[zhat zhat^T 1{j(k) = j}]
obeys the linear recursion

    Z_j'(k+1) = sum over transitions j -> j' of prob * (Abar Z_j Abar^T + Z_j[d-1, d-1] G C G^T),

and E||x(k)||^2, E||xtilde(k)||^2 = E||x(k)||^2 + E||xbar(k-1)||^2 (what Theorem 1's psi bounds) and
E[x(k)] are linear read-outs of sum_j Z_j(k). The operator is stored as one matrix on the stacked
row-major vec(Z_j) (size J d^2): one matrix-vector product per step. What the recursion cannot
describe exactly is refused (`NotCovered`), naming `rsw simulate`.

Process noise w(k) ~ N(0, W_p) and measurement noise v(k) ~ N(0, V_p) (rsw_core.noise) are additive,
zero-mean and independent of zhat, so they keep the recursion exact: each outcome's noise term gains
[I; 0; 0] W_p [I; 0; 0]^T, and a genuine packet (y = x + v) also [B_p K_p; I; 0] V_p [B_p K_p; I; 0]^T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NotRequired, TypedDict

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as splinalg

from rsw_core import switching
from rsw_core.attack_models import gilbert_elliott
from rsw_core.bounds import alpha_given_delivery
from rsw_core.linalg import Array
from rsw_core.scenario import AttackSpec, Scenario, ScenarioError, from_dict

# Operators larger than this (J d^2 rows) are refused: the recursion would be slower than Monte Carlo.
MAX_SIZE = 200_000
DENSE_SIZE = 1_500


class NotCovered(ScenarioError):
    """The scenario has a part the exact recursion cannot describe; Monte Carlo (`rsw simulate`) can."""

    def __init__(self, field_path: str, what: str) -> None:
        super().__init__(field_path, f"{what}: the exact moment recursion does not cover it "
                                     f"(it needs state-free Bernoulli or Gilbert-Elliott attacks and a "
                                     f"time-dependent switching law); use `rsw simulate` (Monte Carlo)")
        self.what = what


def check_covered(sc: Scenario) -> None:
    """Raise NotCovered unless the loop of `sc` is a Markov jump linear system the recursion describes."""
    att = sc.attack
    if sc.switching.law != "time":
        raise NotCovered("switching.law", f"switching law {sc.switching.law!r} picks modes from the state")
    if att.deception.model != "bernoulli":
        raise NotCovered("attack.deception.model", f"deception model {att.deception.model!r} sends recorded states")
    if att.generator in ("worst_case", "adaptive"):
        raise NotCovered("attack.generator", f"generator {att.generator!r} makes x_a depend on the state")
    if att.dos.model == "budgeted":
        raise NotCovered("attack.dos.model", "budgeted DoS depends on the whole attack history")


def xa_moments(spec: AttackSpec, n_x: int) -> tuple[Array, Array]:
    """E[x_a] (n_x,) and Cov[x_a] (n_x, n_x) of the state-free generators (r = spec.bound).

    ball: uniform in the n-ball, E[x x^T] = r^2/(n+2) I (E||x||^2 = r^2 E[U^(2/n)] = r^2 n/(n+2));
    sphere: uniform on the sphere, r^2/n I; constant: the point itself, no spread.
    """
    r = spec.bound
    if spec.generator == "ball":
        return np.zeros(n_x), np.eye(n_x) * r**2 / (n_x + 2)
    if spec.generator == "sphere":
        return np.zeros(n_x), np.eye(n_x) * r**2 / n_x
    if spec.generator == "constant":
        assert spec.constant is not None
        return np.asarray(spec.constant, dtype=np.float64), np.zeros((n_x, n_x))
    raise NotCovered("attack.generator", f"generator {spec.generator!r} makes x_a depend on the state")


@dataclass(frozen=True)
class Step:
    """One channel outcome: probability, the augmented map Abar (d, d), noise G C G^T (d, d), new held mode."""

    prob: float
    Abar: Array
    W: Array
    held: int  # sigma_bar(k), 1-based
    dropped: bool


def channel_steps(sc: Scenario, p: int, q: int, drop: float,
                  xa: tuple[Array, Array] | None = None) -> list[Step]:
    """The outcomes of step k of eq. (3) in plant mode p from held mode q, drop probability `drop`.

    xa: (E[x_a], Cov[x_a]) when the caller has them (xa_moments of the scenario's attack).
    """
    n, d = sc.n_x, 2 * sc.n_x + 1
    A, B, K = sc.A[p - 1], sc.B[p - 1], sc.K
    BKp, BKq = B @ K[p - 1], B @ K[q - 1]
    a_deliv = alpha_given_delivery(sc.attack.alpha_bar, sc.attack.beta_bar, sc.attack.dependent) \
        if sc.attack.dos.model == "bernoulli" else sc.attack.alpha_bar
    mean, cov = xa_moments(sc.attack, n) if xa is None else xa
    eye = np.eye(n)
    # Additive noise (rsw_core.noise), independent of zhat: w(k) enters x(k+1) in every outcome; v(k)
    # only through a genuine packet, y = x + v, which the controller holds and feeds back.
    Wp = np.zeros((d, d))
    if sc.noise.process is not None:
        Wp[:n, :n] = sc.noise.process[p - 1]
    Gv = np.concatenate([BKp, eye, np.zeros((1, n))])
    Vp = np.zeros((d, d)) if sc.noise.measurement is None else Gv @ sc.noise.measurement[p - 1] @ Gv.T
    out: list[Step] = []
    if drop > 0.0:
        Ad = np.zeros((d, d))
        Ad[:n, :n], Ad[:n, n:2 * n], Ad[n:2 * n, n:2 * n], Ad[-1, -1] = A, BKq, eye, 1.0
        out.append(Step(drop, Ad, Wp.copy(), q, True))
    if drop < 1.0 and a_deliv < 1.0:
        At = np.zeros((d, d))
        At[:n, :n], At[n:2 * n, :n], At[-1, -1] = A + BKp, eye, 1.0
        out.append(Step((1.0 - drop) * (1.0 - a_deliv), At, Wp + Vp, p, False))
    if drop < 1.0 and a_deliv > 0.0:
        Af = np.zeros((d, d))
        Af[:n, :n], Af[:n, -1], Af[n:2 * n, -1], Af[-1, -1] = A, BKp @ mean, mean, 1.0
        G = np.concatenate([BKp, eye, np.zeros((1, n))])
        out.append(Step((1.0 - drop) * a_deliv, Af, G @ cov @ G.T + Wp, p, False))
    return out


def _drop_probs(sc: Scenario) -> tuple[list[int], dict[int, float], dict[int, float]]:
    """Channel memory states g, P(drop | g), and the distribution of g at k = -1 (stationary).

    Bernoulli: no memory (g = 0 only). Gilbert-Elliott: g = the last packet was dropped; the
    simulator draws beta(0) with P = beta_bar, which is one step of the chain from its stationary law.
    """
    att = sc.attack
    if isinstance(att.dos, gilbert_elliott.GilbertElliottParams):
        enter, stay = gilbert_elliott.gilbert_elliott_probs(att.beta_bar, att.dos.burst)
        return [0, 1], {0: enter, 1: stay}, {0: 1.0 - att.beta_bar, 1: att.beta_bar}
    return [0], {0: att.beta_bar}, {0: 1.0}


def _plant_moves(sc: Scenario, p: int, age: int) -> list[tuple[float, int, int]]:
    """Random dwell: (prob, next mode, next age) from mode p whose interval has lasted age+1 steps.

    Interval lengths are uniform on [dwell, dwell_max] (switching.time_schedule), so the interval ends
    after this step with hazard 1/(dwell_max - age) once age + 1 >= dwell; the next mode is uniform among
    the others (the next in turn for two modes, the same for one).
    """
    sw, m = sc.switching, sc.n_modes
    dmax = sw.dwell_max or sw.dwell
    hazard = 0.0 if age + 1 < sw.dwell else 1.0 / (dmax - age)
    out: list[tuple[float, int, int]] = []
    if hazard < 1.0:
        out.append((1.0 - hazard, p, age + 1))
    if hazard > 0.0:
        others = [p] if m == 1 else ([p % m + 1] if m == 2 else [o for o in range(1, m + 1) if o != p])
        out += [(hazard / len(others), o, 0) for o in others]
    return out


@dataclass(frozen=True)
class Chain:
    """The jump linear system of a scenario: operators on the stacked vec(Z_j), size D = J d^2.

    ops[p] is the one-step operator in plant mode p (periodic switching; the schedule is known), or
    ops[0] the single operator of random dwell (the plant mode is part of j). readout (2 + n_x, D)
    maps the vector to E||x||^2, E||xtilde||^2, E[x].
    """

    scenario: Scenario
    labels: tuple[tuple[int, ...], ...]  # j = (held mode q, channel memory g) or (p, age, q, g)
    d: int
    ops: dict[int, Any]  # (D, D) numpy array or scipy CSR matrix
    v0: Array  # (D,)
    readout: Array  # (2 + n_x, D)

    @property
    def size(self) -> int:
        """D, the number of unknowns (J d^2)."""
        return int(self.v0.shape[0])


def build(sc: Scenario) -> Chain:
    """The Chain of `sc` (raises NotCovered for what it cannot describe)."""
    check_covered(sc)
    n, m, d = sc.n_x, sc.n_modes, 2 * sc.n_x + 1
    gs, drop, g0 = _drop_probs(sc)
    periodic = sc.switching.kind == "periodic"
    dmax = sc.switching.dwell_max or sc.switching.dwell
    labels: list[tuple[int, ...]]
    if periodic:
        labels = [(q, g) for q in range(1, m + 1) for g in gs]
    else:
        labels = [(p, a, q, g) for p in range(1, m + 1) for a in range(dmax) for q in range(1, m + 1) for g in gs]
    size = len(labels) * d * d
    if size > MAX_SIZE:
        raise NotCovered("switching.dwell_max", f"{len(labels)} jump states of {d}x{d} moments ({size} unknowns, "
                                                f"more than {MAX_SIZE})")
    index = {lab: i for i, lab in enumerate(labels)}
    mass = (d - 1) * d + d - 1
    cache: dict[tuple[int, int, int], list[Step]] = {}
    xa = xa_moments(sc.attack, n)
    dd = d * d

    def steps_of(p: int, q: int, g: int) -> list[Step]:
        if (p, q, g) not in cache:
            cache[(p, q, g)] = channel_steps(sc, p, q, drop[g], xa)
        return cache[(p, q, g)]

    def block(st: Step) -> Array:
        # vec(Abar Z Abar^T) = (Abar kron Abar) vec(Z) for row-major vec; the noise enters through the mass.
        A = st.Abar
        blk = (A[:, None, :, None] * A[None, :, None, :]).reshape(dd, dd)
        blk[:, mass] += st.W.ravel()
        return blk

    def assemble(entries: dict[tuple[int, int], Array]) -> Any:
        if size <= DENSE_SIZE:
            dense = np.zeros((size, size))
            for (jt, jf), blk in entries.items():
                dense[jt * dd:(jt + 1) * dd, jf * dd:(jf + 1) * dd] += blk
            return dense
        rows, cols, vals = [], [], []
        grid_r, grid_c = np.divmod(np.arange(dd * dd), dd)
        for (jt, jf), blk in entries.items():
            rows.append(jt * dd + grid_r)
            cols.append(jf * dd + grid_c)
            vals.append(blk.ravel())
        mat = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                shape=(size, size))
        mat.eliminate_zeros()
        return mat

    ops: dict[int, Any] = {}
    if periodic:
        for p in range(1, m + 1):
            entries: dict[tuple[int, int], Array] = {}
            for (q, g), jf in ((lab, index[lab]) for lab in labels):
                for st in steps_of(p, q, g):
                    jt = index[(st.held, int(st.dropped) if len(gs) == 2 else 0)]
                    entries[(jt, jf)] = entries.get((jt, jf), 0.0) + st.prob * block(st)
            ops[p] = assemble(entries)
    else:
        entries = {}
        for lab in labels:
            p, a, q, g = lab
            moves = _plant_moves(sc, p, a)
            for st in steps_of(p, q, g):
                blk = st.prob * block(st)
                g2 = int(st.dropped) if len(gs) == 2 else 0
                for pm, p2, a2 in moves:
                    key = (index[(p2, a2, st.held, g2)], index[lab])
                    entries[key] = entries.get(key, 0.0) + pm * blk
        ops[0] = assemble(entries)

    zhat = np.concatenate([sc.x0, sc.xbar0, [1.0]])
    Z0 = np.outer(zhat, zhat).ravel()
    v0 = np.zeros(size)
    mode0 = sc.switching.initial_mode
    for g, pg in g0.items():
        if pg > 0.0:
            j = index[(mode0, g) if periodic else (mode0, 0, mode0, g)]
            v0[j * d * d:(j + 1) * d * d] = pg * Z0
    readout = np.zeros((2 + n, d * d))
    for i in range(n):
        readout[0, i * d + i] = 1.0
        readout[2 + i, i * d + d - 1] = 1.0
    for i in range(2 * n):
        readout[1, i * d + i] = 1.0
    return Chain(sc, tuple(labels), d, ops, v0, np.tile(readout, (1, len(labels))))


@dataclass(frozen=True)
class Curves:
    """Exact moments over k = 0..N."""

    ms_x: Array  # (N+1,) E||x(k)||^2
    ms_xtilde: Array  # (N+1,) E||x(k)||^2 + E||xbar(k-1)||^2, xbar(-1) = xbar0
    mean_x: Array  # (N+1, n_x) E[x(k)]


def _schedule(sc: Scenario, steps: int) -> np.ndarray:
    """sigma(k), k = 0..steps, of periodic switching (no randomness, so any seed gives it)."""
    return switching.time_schedule(sc.switching, sc.n_modes, steps, sc.seed, 0)


def _period(sc: Scenario) -> int:
    """The period of periodic switching: every mode in turn for `dwell` steps."""
    return sc.switching.dwell * max(1, sc.n_modes)


def _cycle(ch: Chain) -> tuple[int, Array, Array]:
    """(T, R Phi_t stacked for t = 0..T-1 (T * rows, D), Phi): the read-outs over one period and its map."""
    sc = ch.scenario
    T = _period(sc)
    sigma = _schedule(sc, T)
    R = ch.readout
    blocks = [R]
    M = np.eye(ch.size)
    for t in range(T):
        M = ch.ops[int(sigma[t])] @ M
        if t + 1 < T:
            blocks.append(R @ M)
    return T, np.concatenate(blocks), M


def curves(sc: Scenario, steps: int | None = None, chain: Chain | None = None) -> Curves:
    """E||x(k)||^2, E||xtilde(k)||^2 and E[x(k)] for k = 0..steps (default: the scenario's steps)."""
    ch = build(sc) if chain is None else chain
    n_steps = sc.steps if steps is None else steps
    R = ch.readout
    with np.errstate(over="ignore", invalid="ignore"):
        if 0 in ch.ops:
            L = ch.ops[0]
            out = np.empty((n_steps + 1, R.shape[0]))
            v = ch.v0
            for k in range(n_steps):
                out[k] = R @ v
                v = L @ v
            out[n_steps] = R @ v
        else:
            # Periodic: sigma has period T from k = 0, so one period's read-outs R Phi_t (t = 0..T-1) and the
            # period map Phi are formed once; each period is then two matrix-vector products.
            T, Rcycle, Phi = _cycle(ch)
            out = np.empty((n_steps + 1, R.shape[0]))
            v = ch.v0
            for k0 in range(0, n_steps + 1, T):
                take = min(T, n_steps + 1 - k0)
                out[k0:k0 + take] = (Rcycle[:take * R.shape[0]] @ v).reshape(take, R.shape[0])
                v = Phi @ v
    return Curves(ms_x=out[:, 0], ms_xtilde=out[:, 1], mean_x=out[:, 2:])


@dataclass(frozen=True)
class SteadyState:
    """The limit of the moments: a cycle of `period` steps (periodic switching) or a point (random dwell).

    Phase t of the cycle is the steps k = t mod period (k large). ms_radius is the spectral radius of the
    one-period second-moment map: below 1 the loop is mean-square stable and the moments converge to
    this cycle from any start; at or above 1 the figures are None.
    """

    period: int
    ms_radius: float
    stable: bool
    ms_x: Array | None  # (period,)
    ms_xtilde: Array | None  # (period,)
    mean_x: Array | None  # (period, n_x)

    @property
    def sup_ms_xtilde(self) -> float:
        """max over the period of E||xtilde||^2 (inf when not mean-square stable)."""
        return math.inf if self.ms_xtilde is None else float(self.ms_xtilde.max())

    @property
    def sup_ms_x(self) -> float:
        """max over the period of E||x||^2 (inf when not mean-square stable)."""
        return math.inf if self.ms_x is None else float(self.ms_x.max())


def _parts(d: int, J: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices of the masses, first moments and second moments in the stacked vec(Z_j)."""
    r, c = np.divmod(np.arange(d * d), d)
    last = d - 1
    kinds = np.where((r == last) & (c == last), 0, np.where((r == last) | (c == last), 1, 2))
    offs = (np.arange(J) * d * d)[:, None]
    idx = (offs + np.arange(d * d)[None, :]).ravel()
    k = np.tile(kinds, J)
    return idx[k == 0], idx[k == 1], idx[k == 2]


def _spectral_radius(M: Any) -> float:
    if sparse.issparse(M):
        if M.shape[0] <= 300:
            return _spectral_radius(M.toarray())
        vals = splinalg.eigs(M, k=1, which="LM", return_eigenvectors=False, maxiter=10_000, tol=1e-10)
        return float(np.abs(vals).max())
    return float(np.abs(np.linalg.eigvals(M)).max()) if M.size else 0.0


def steady_state(sc: Scenario, chain: Chain | None = None) -> SteadyState:
    """The limit cycle of the moments, solved directly: the fixed point of the one-period map.

    The one-period map Phi (product of the period's step operators; random dwell: the one operator) is
    block triangular: masses map to masses (a stochastic matrix), first moments from first moments and
    masses, second moments from all three. So the fixed point is three linear solves: the stationary
    masses, then (I - Phi_ff) f = Phi_fm pi, then (I - Phi_ss) s = Phi_sf f + Phi_sm pi.
    """
    ch = build(sc) if chain is None else chain
    J = len(ch.labels)
    if 0 in ch.ops:
        period, Phi = 1, ch.ops[0]
        cycle_ops = [Phi]
    else:
        period = _period(sc)
        sigma = _schedule(sc, period)
        cycle_ops = [ch.ops[int(sigma[t])] for t in range(period)]
        Phi = np.eye(ch.size)
        for t0 in range(0, period, sc.switching.dwell):  # each mode in turn from the initial one, dwell steps
            Phi = np.linalg.matrix_power(ch.ops[int(sigma[t0])], sc.switching.dwell) @ Phi
    im, i1, i2 = _parts(ch.d, J)
    is_sparse = sparse.issparse(Phi)
    if is_sparse:
        Phi = sparse.csr_matrix(Phi)

    def sub(rows: np.ndarray, cols: np.ndarray) -> Any:
        return Phi[rows][:, cols] if is_sparse else Phi[np.ix_(rows, cols)]

    def solve(M: Any, rhs: Array) -> Array:
        if is_sparse:
            eye = sparse.identity(M.shape[0], format="csc")
            return np.asarray(splinalg.spsolve(sparse.csc_matrix(eye - M), rhs))
        return np.linalg.solve(np.eye(M.shape[0]) - M, rhs)

    Pmm = sub(im, im)
    Pmm = Pmm.toarray() if is_sparse else Pmm
    # Stationary masses: (Pmm - I) pi = 0 with sum(pi) = 1 (least squares takes the consistent system).
    lhs = np.vstack([Pmm - np.eye(J), np.ones((1, J))])
    pi = np.linalg.lstsq(lhs, np.concatenate([np.zeros(J), [1.0]]), rcond=None)[0]
    Pss = sub(i2, i2)
    radius = _spectral_radius(Pss)
    n = sc.n_x
    if not radius < 1.0:
        return SteadyState(period, radius, False, None, None, None)
    f = solve(sub(i1, i1), sub(i1, im) @ pi)
    s = solve(Pss, sub(i2, i1) @ f + sub(i2, im) @ pi)
    v = np.empty(ch.size)
    v[im], v[i1], v[i2] = pi, f, s
    rows = np.empty((period, 2 + n))
    for t in range(period):
        rows[t] = ch.readout @ v
        v = cycle_ops[t] @ v
    return SteadyState(period, radius, True, rows[:, 0], rows[:, 1], rows[:, 2:])


class PsiComparison(TypedDict):
    """`versus_psi`'s figures (also merged into `analyse`'s result); None where a figure does not exist."""

    psi: float | None
    psi_source: str
    sup_ms_xtilde: float | None
    psi_over_sup: float | None
    psi_holds: bool | None


def versus_psi(sc: Scenario, ss: SteadyState) -> PsiComparison:
    """sup_k E||xtilde(k)||^2 in steady state beside psi (rsw_core.psi: the bound that applies) and psi over it."""
    from rsw_core.psi import applicable_bound

    bound = applicable_bound(sc)
    sup = ss.sup_ms_xtilde
    ratio = None
    if bound.psi is not None and math.isfinite(sup) and sup > 0.0:
        ratio = bound.psi / sup
    return {"psi": bound.psi, "psi_source": bound.source, "sup_ms_xtilde": sup if math.isfinite(sup) else None,
            "psi_over_sup": ratio,
            "psi_holds": None if bound.psi is None or not math.isfinite(sup) else bool(sup <= bound.psi)}


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _finite_list(a: Array) -> list[Any]:
    return [_finite(float(v)) for v in np.asarray(a).ravel()] if a.ndim == 1 else [_finite_list(r) for r in a]


def analyse(sc: Scenario, steps: int | None = None, psi: float | None = None,
            with_psi: bool = True) -> dict[str, Any]:
    """JSON-ready exact figures: the curves over k = 0..steps, the steady state, and psi beside it.

    Non-finite values (a mean-square unstable loop overflows) are None. `psi` overrides the designed
    bound (as `rsw stress --psi`); with_psi=False skips it (no LMI solve).
    """
    import time

    t0 = time.perf_counter()
    ch = build(sc)
    cv = curves(sc, steps, ch)
    ss = steady_state(sc, ch)
    seconds = time.perf_counter() - t0
    n_steps = sc.steps if steps is None else steps
    out: dict[str, Any] = {
        "scenario": sc.name, "steps": n_steps, "sample_time": sc.sample_time, "switching": sc.switching.kind,
        "dos": sc.attack.dos.model, "unknowns": ch.size, "jump_states": len(ch.labels),
        "k": list(range(n_steps + 1)), "ms_x": _finite_list(cv.ms_x), "ms_xtilde": _finite_list(cv.ms_xtilde),
        "mean_x": _finite_list(cv.mean_x),
        "steady_state": {
            "period": ss.period, "ms_radius": ss.ms_radius, "stable": ss.stable,
            "ms_x": None if ss.ms_x is None else _finite_list(ss.ms_x),
            "ms_xtilde": None if ss.ms_xtilde is None else _finite_list(ss.ms_xtilde),
            "sup_ms_x": _finite(ss.sup_ms_x), "sup_ms_xtilde": _finite(ss.sup_ms_xtilde)},
        "sup_ms_xtilde_over_steps": _finite(float(np.max(cv.ms_xtilde))),
        "seconds": seconds,
    }
    if with_psi:
        if psi is not None:
            sup = ss.sup_ms_xtilde
            out.update(psi=psi, psi_source="--psi", sup_ms_xtilde=_finite(sup),
                       psi_over_sup=psi / sup if math.isfinite(sup) and sup > 0 else None,
                       psi_holds=bool(sup <= psi) if math.isfinite(sup) else None)
        else:
            out.update(versus_psi(sc, ss))
    return out


class McComparison(TypedDict):
    """`beside_mc`'s JSON-ready comparison: only ``covered`` (and why not) when the recursion cannot describe it."""

    covered: bool
    reason: NotRequired[str]  # not covered: NotCovered's message
    what: NotRequired[str]  # not covered: the field or feature it cannot describe
    quantity: NotRequired[str]  # "ms_x" or "ms_xtilde": the curve compared
    ms_x: NotRequired[list[float | None]]  # (N+1,) exact E||x(k)||^2, None where not finite
    ms_xtilde: NotRequired[list[float | None]]  # (N+1,) exact E||xtilde(k)||^2
    final: NotRequired[float | None]
    mc_within_95: NotRequired[float | None]
    max_abs_z: NotRequired[float | None]
    # Added by stress.exact_figures over the tail of the exact curve.
    tail_ms: NotRequired[float]
    max_ms_in_tail: NotRequired[float]
    bound_holds_in_mean: NotRequired[bool]


def beside_mc(sc: Scenario, mc_mean: Array, mc_se: Array, quantity: str = "ms_x") -> McComparison:
    """The exact curve beside a Monte Carlo mean (N+1,) with standard errors (N+1,): JSON-ready.

    quantity: "ms_x" (E||x||^2) or "ms_xtilde" (what psi bounds) is the one compared. mc_within_95 is the
    fraction of steps k >= 1 where the Monte Carlo mean lies within 1.96 standard errors of the exact
    value (about 0.95 when both are right; heavy tails make the standard error optimistic).
    {"covered": False, "reason": ...} when the recursion cannot describe the scenario.
    """
    try:
        cv = curves(sc, steps=len(mc_mean) - 1)
    except NotCovered as exc:
        return {"covered": False, "reason": str(exc), "what": exc.what}
    exact = cv.ms_x if quantity == "ms_x" else cv.ms_xtilde
    mean, se = np.asarray(mc_mean, dtype=float), np.asarray(mc_se, dtype=float)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        dev = np.abs(mean - exact)[1:]
        inside = dev <= 1.96 * se[1:] + 1e-9 * np.abs(exact[1:])
        z = np.where(se[1:] > 0, dev / np.where(se[1:] > 0, se[1:], 1.0), 0.0)
    return {"covered": True, "quantity": quantity, "ms_x": _finite_list(cv.ms_x),
            "ms_xtilde": _finite_list(cv.ms_xtilde), "final": _finite(float(exact[-1])),
            "mc_within_95": float(inside.mean()) if inside.size else None,
            "max_abs_z": _finite(float(z.max())) if z.size else None}


def beside_sweep(sc: Scenario, param: str, rows: list[dict[str, Any]]) -> None:
    """Add the truth beside each row's psi: the exact steady-state sup E||xtilde||^2 at the row's attack.

    The row's value is the attack's own rate (or deception bound) too, not only the design rate the LMIs
    use, and the gains are the row's (Theorem 2: synthesised for it; Theorem 1: the scenario's), so
    psi / truth is Theorem 1's conservatism at that point.
    """
    key = {"alpha": "alpha_bar", "beta": "beta_bar", "gamma": "gamma"}[param]
    for row in rows:
        data = sc.to_dict()
        data["attack"][key] = row[param]
        if row.get("K") is not None:
            data["controller"]["K"] = row["K"]
        ss = steady_state(from_dict(data))
        sup = ss.sup_ms_xtilde if ss.stable else None
        row.update(exact_sup_ms_xtilde=sup, exact_sup_ms_x=ss.sup_ms_x if ss.stable else None,
                   exact_ms_radius=ss.ms_radius, exact_period=ss.period,
                   psi_over_exact=row["psi"] / sup if row["psi"] is not None and sup else None)
