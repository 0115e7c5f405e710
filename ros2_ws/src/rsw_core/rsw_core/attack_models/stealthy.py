"""Stealthy deception: false data that keeps a residual detector under its threshold, pushing the state.

From step `start` on, every packet is replaced by x_a = yhat + Sigma^1/2 s, where yhat is the
controller's one-step prediction A_q y(k-1) + B_q u(k-1) (rsw_core.detect) and ||s||^2 is the
detector's remaining budget (chi2: the threshold; window_chi2: the threshold minus the window's
other terms; CUSUM: threshold + bias - S(k-1)), times `margin`. So z(k) = ||s||^2 never exceeds the
threshold (the window's budget can be negative if genuine terms still in it at `start` already exceed
the threshold: then x_a = yhat, z = 0, and the alarm is the noise's). Within that ellipsoid s points
where the plant's next V = x(k+1)^T P x(k+1) grows most,
x(k+1) = A_p y + B_p K_p x_a (the attacker's view y of x(k); P the controller's P_p when it is on x,
else I), found by projected gradient ascent on the sphere as the adaptive generator does. If x_a then
exceeds the deception bound it is pulled back towards yhat onto the bound (||yhat|| > bound: yhat
itself, z = 0). The attacker mirrors the controller's residual and detector from what it sends, so it
assumes every packet arrives and the time law's u = K_sigma y (both checked when the run starts).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from rsw_core import detect
from rsw_core.attack_models.base import BoolArray, Kind, Nominal, Params, ParseContext
from rsw_core.fields import ScenarioError, choice, integer, number
from rsw_core.linalg import Array, matvec, modal, sqnorm

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario

ITERATIONS = 50


@dataclass(frozen=True)
class StealthyParams(Params):
    """Which detector is evaded and from when.

    Attributes:
        detector: chi2, window_chi2 or cusum (rsw_core.detect).
        threshold: the detector's threshold, in its statistic's units (`rsw detect` sets it).
        start: first attacked step (>= 1).
        window: window_chi2's window in tests (default 10).
        bias: CUSUM's drift (default n_x + sqrt(2 n_x)).
        margin: fraction of the budget spent, in (0, 1] (default 0.999: a rounding-proof edge).
    """

    model: ClassVar[str] = "stealthy"
    detector: str
    threshold: float
    start: int
    window: int | None = None
    bias: float | None = None
    margin: float | None = None


def _unit(v: Array, fallback: Array) -> Array:
    n = np.sqrt(sqnorm(v))
    ok = n > 0.0
    return np.where(ok[..., None], v / np.where(ok, n, 1.0)[..., None], fallback)


class StealthyDeception:
    """One run's (batch ()) or R runs' ((R,)) stealthy attacker."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        p = sc.attack.deception
        assert isinstance(p, StealthyParams)
        if sc.strategy_law:
            raise ScenarioError("attack.deception.model", "the stealthy attacker mirrors u = K_sigma y of the "
                                                          "time law; use switching.law: time")
        if sc.attack.beta_bar > 0.0:
            raise ScenarioError("attack.beta_bar", "the stealthy attacker assumes every packet arrives; set "
                                                   "attack.beta_bar: 0 (no DoS) with deception model stealthy")
        self.p, self.sc = p, sc
        self.model = detect.ResidualModel.of(sc)
        self.det = detect.make(p.detector, p.threshold, sc.n_x, p.window or detect.DEFAULT_WINDOW, p.bias)
        self.res = detect.residual_initial(batch, sc.n_x, sc.n_u)
        self.state = self.det.initial(batch)
        self.margin = 0.999 if p.margin is None else p.margin
        # The most any one step may spend (the window's budget is unbounded until it fills).
        self.cap = p.threshold + (self.det.bias if isinstance(self.det, detect.Cusum) else 0.0)
        P = sc.P[:, :sc.n_x, :sc.n_x] if sc.P is not None and sc.P.shape[-1] == sc.n_x else None
        self.P = np.broadcast_to(np.eye(sc.n_x), sc.A.shape).copy() if P is None else P
        self.BK = np.einsum("pij,pjk->pik", sc.B, sc.K)

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        """(alpha(k), x_a(k)): from ``start`` on, the x_a (batch, n_x) that pushes V up most.

        The detector's budget caps each step's residual, so the statistic stays under the threshold.
        """
        sc, p = self.sc, self.p
        active = k >= p.start
        x_a = x.copy()
        if active:
            idx = np.asarray(sigma) - 1
            yhat = self.model.predict(self.res.y_prev, self.res.u_prev, self.res.q_prev)
            budget = np.minimum(self.det.budget(self.state), self.cap)
            rho = np.sqrt(np.maximum(budget, 0.0) * self.margin)
            L = self.model.root[np.asarray(self.res.q_prev) - 1, idx]
            BK = modal(self.BK, sigma)
            G = np.einsum("...ij,...jk->...ik", BK, L)
            Gt_P = np.einsum("...ji,...jk->...ik", G, modal(self.P, sigma))
            c = matvec(modal(sc.A, sigma), x) + matvec(BK, yhat)
            s = _unit(matvec(Gt_P, c), _unit(direction, direction)) * rho[..., None]
            for _ in range(ITERATIONS):
                g = matvec(Gt_P, c + matvec(G, s))
                s = np.where((sqnorm(g) > 0.0)[..., None], _unit(g, s) * rho[..., None], s)
            d = matvec(L, s)
            # Largest t in [0, 1] with ||yhat + t d|| <= bound (convex in t; yhat inside the ball).
            bound = sc.attack.bound
            a2, b1, c0 = sqnorm(d), (yhat * d).sum(axis=-1), sqnorm(yhat) - bound * bound
            disc = np.sqrt(np.maximum(b1 * b1 - a2 * c0, 0.0))
            t = np.where(a2 > 0.0, (-b1 + disc) / np.where(a2 > 0.0, a2, 1.0), 1.0)
            t = np.where(c0 > 0.0, 0.0, np.clip(t, 0.0, 1.0))
            x_a = yhat + t[..., None] * d
        sent = x_a
        z, tested, _ = detect.residual_step(self.model, self.res, np.ones(np.shape(x)[:-1], dtype=bool), sent,
                                            sigma)
        self.state, _, _, _ = self.det.step(self.state, z, tested)
        detect.residual_control(self.res, matvec(modal(sc.K, sigma), sent))
        return np.full(np.shape(x)[:-1], active, dtype=bool), x_a


class Plugin(Nominal):
    """attack.deception: {model: stealthy, detector, threshold, start, window, bias, margin}."""

    name = "stealthy"
    kind: Kind = "deception"
    bernoulli = False
    params: tuple[str, ...] = ("detector", "threshold", "start", "window", "bias", "margin")
    required: tuple[str, ...] = ("detector", "threshold", "start")
    units: Mapping[str, str] = {
        "detector": "chi2, window_chi2 or cusum", "threshold": "the detector's threshold (statistic units)",
        "start": "first attacked step, >= 1", "window": "window_chi2's window in tests (default 10)",
        "bias": "CUSUM drift (default n_x + sqrt(2 n_x))", "margin": "fraction of the budget spent, (0, 1]"}
    summary = ("false data that keeps a residual detector (chi2, window_chi2, cusum) under its threshold while "
               "pushing V up (needs noise)")

    def parse(self, block: Mapping[str, Any], where: str, ctx: ParseContext) -> StealthyParams:
        """The detector's name and threshold (statistic units), start [steps] within the run; optional knobs."""
        det = choice(block["detector"], f"{where}.detector", detect.DETECTORS)
        threshold = number(block["threshold"], f"{where}.threshold", 0.0, lo_open=True)
        start = integer(block["start"], f"{where}.start", 1)
        if ctx.steps is not None and start >= ctx.steps:
            raise ScenarioError(f"{where}.start", f"the attack would start at step {start}, after the run's "
                                                  f"{ctx.steps} steps")
        window = integer(block["window"], f"{where}.window", 1, 100_000) if block.get("window") is not None else None
        bias = number(block["bias"], f"{where}.bias", 0.0) if block.get("bias") is not None else None
        margin = number(block["margin"], f"{where}.margin", 0.0, 1.0, lo_open=True) \
            if block.get("margin") is not None else None
        return StealthyParams(detector=det, threshold=threshold, start=start, window=window, bias=bias, margin=margin)

    def note(self, attack: AttackSpec) -> str:
        """Not Bernoulli: say so in ``rsw design``'s note."""
        return "stealthy deception (not Bernoulli: stays under a detector's threshold)"

    def process(self, sc: Scenario, batch: tuple[int, ...]) -> StealthyDeception:
        """The stealthy attacker of ``sc`` for batch shape ``batch`` (() or (R,))."""
        return StealthyDeception(sc, batch)


MODEL = Plugin()
