"""Scalar figures of Theorem 1: c, mu_bar, tau_d*, psi and ell."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rsw_core.linalg import Array


def alpha_given_delivery(alpha: float, beta: float, dependent: bool) -> float:
    """P(alpha = 1 | beta = 0): the deception rate among delivered packets (Psi_p; the monitor's reference)."""
    if not dependent:
        return alpha
    return alpha / (1.0 - beta) if beta < 1.0 else 0.0


def c_factor(beta_bar: float, rho_s: float, rho_u: float) -> float:
    """c = beta_bar (1 + rho_u) / (1 - rho_s); Theorem 1 needs c < 1."""
    return beta_bar * (1.0 + rho_u) / (1.0 - rho_s)


def mu_bar(mu: float, beta_bar: float, rho_s: float, rho_u: float) -> float:
    """mu_bar = mu (2 - beta_bar - c) / (1 - c), the worst mean-square jump after a switch."""
    c = c_factor(beta_bar, rho_s, rho_u)
    if c >= 1.0:
        raise ValueError(f"c = {c:.6g} >= 1: Theorem 1 does not apply")
    return mu * (2.0 - beta_bar - c) / (1.0 - c)


def tau_d_star(mu: float, beta_bar: float, rho_s: float, rho_u: float) -> float:
    """tau_d* = -ln(mu_bar) / ln(1 - rho_s), eq. (taud)."""
    return -math.log(mu_bar(mu, beta_bar, rho_s, rho_u)) / math.log(1.0 - rho_s)


def psi(mu_bar_value: float, eps: float, gamma: float, rho_s: float, P: Sequence[Array]) -> float:
    """Asymptotic bound psi = mu_bar eps gamma^2 / (rho_s min_p lambda_min(P_p))."""
    lam = min(float(np.linalg.eigvalsh(p).min()) for p in P)
    return mu_bar_value * eps * gamma**2 / (rho_s * lam)


def ell(mu_bar_value: float, eps: float, gamma: float, rho_s: float, P: Sequence[Array],
        xtilde0: Array, mode0: int) -> float:
    """Security level ell = mu_bar max{V(0), eps gamma^2 / rho_s} / min_p lambda_min(P_p)."""
    lam = min(float(np.linalg.eigvalsh(p).min()) for p in P)
    v0 = float(xtilde0 @ P[mode0 - 1] @ xtilde0)
    return mu_bar_value * max(v0, eps * gamma**2 / rho_s) / lam
