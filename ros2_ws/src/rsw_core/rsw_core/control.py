"""The controller of eq. (3): u(k) = K_{sigma_bar(k)} xbar(k), holding xbar and sigma_bar under DoS."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rsw_core.linalg import Array, cmatvec, matvec, modal

IntArray = np.ndarray


def hold(delivered: np.ndarray, measured: Array, measured_mode: IntArray, xbar_prev: Array,
         sbar_prev: IntArray) -> tuple[Array, IntArray]:
    """xbar(k), sigma_bar(k): the packet's content when it arrived, else what was held."""
    xbar = np.where(np.asarray(delivered)[..., None], measured, xbar_prev)
    sbar = np.where(delivered, measured_mode, sbar_prev)
    return xbar, sbar


def feedback(K: Array, sbar: IntArray, xbar: Array) -> Array:
    """u = K_{sbar} xbar with 1-based modes; K is (m, n_u, n_x)."""
    return matvec(modal(K, sbar), xbar)


def switched_feedback(K: Array, strategy: IntArray, delivered: np.ndarray, measured: Array,
                      mode: IntArray) -> Array:
    """Section 3.2: Strategy 1 applies u = K_sigma xhat with xhat = 0 under DoS; Strategy 2 u = 0."""
    u = matvec(modal(K, mode), measured)
    on = np.asarray(delivered) & (np.asarray(strategy) == 1)
    return np.where(on[..., None], u, 0.0)


def step(K: Array, strategy_law: bool, delivered: np.ndarray, measured: Array, measured_mode: IntArray,
         strategy: IntArray, xbar_prev: Array, sbar_prev: IntArray) -> tuple[Array, IntArray, Array]:
    """One controller step of eq. (3): (xbar(k), sigma_bar(k), u(k)).

    The controller node and the simulator (batch shape (R,)) both call this, so which law applies is
    decided here alone: with `strategy_law` (the state and mixed laws of Section 3.2,
    `Scenario.strategy_law`) the packet's strategy selects u, otherwise u = K_{sigma_bar} xbar. See
    `step_one` for one run as Python floats.
    """
    xbar, sbar = hold(delivered, measured, measured_mode, xbar_prev, sbar_prev)
    u = switched_feedback(K, strategy, delivered, measured, sbar) if strategy_law else feedback(K, sbar, xbar)
    return xbar, sbar, u


def step_one(K: Sequence[Sequence[Sequence[float]]], strategy_law: bool, delivered: bool, measured: list[float],
             measured_mode: int, strategy: int, xbar_prev: list[float],
             sbar_prev: int) -> tuple[list[float], int, list[float]]:
    """`step` for one run as Python floats (the controller node), K as nested lists: the same floats.

    Held or fed through, the values are copied, never computed; u is linalg.cmatvec's sums (matvec's
    order), and the strategy law's u = 0 is +0.0 as np.where(..., 0.0) gives it.
    """
    xbar, sbar = (measured, measured_mode) if delivered else (xbar_prev, sbar_prev)
    if strategy_law:
        u = cmatvec(K[sbar - 1], measured) if delivered and strategy == 1 else [0.0] * len(K[0])
    else:
        u = cmatvec(K[sbar - 1], xbar)
    return list(xbar), sbar, u
