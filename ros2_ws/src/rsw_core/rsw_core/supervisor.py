"""Plant-side supervisor of the state-dependent and mixed switching laws (Section 3.2).

It sees the true state and decides, at every step k, the mode sigma(k) and the strategy
(1: feedback u = K_sigma xhat with dwell tau_d1; 2: u = 0 with state-dependent switching).
Vectorized over leading batch axes, so the plant node (one run) and the simulator (R runs)
call the same code. Choices where the paper is ambiguous (see README, "Mixed switching"):

- switch condition: Strategy 2 switches when phi(k) > 0, phi = x'Q_p x - mu min_{q!=p} x'Q_q x
  (eq. switching_law2 and the proof of Theorem 3: mu V(k_s^+) < V(k_s^-)); the "phi <= 0" of
  eq. (state_switching) is read as the condition for staying.
- target mode: argmin_{q != p} x'Q_q x, which makes mu V(k_s^+) < V(k_s^-) and, for mu >= 1,
  phi <= 0 right after the switch (no chattering at one instant).
- tau_d2 is a minimum dwell between state-dependent switches (inf{k >= k_s + tau_d2 : ...});
  Theorem 3 needs tau_d2 <= tau_d2*, so it is an upper limit on that minimum.
- strategy change: 1 -> 2 when ||x(k)|| <= threshold and k >= k_s + tau_d1; 2 -> 1 as soon as
  ||x(k)|| > threshold. The paper writes the threshold as gamma^2 next to its printed bound
  ||x_a|| <= gamma^2; rsw uses the deception bound actually in force (gamma by default).
- Strategy 1 switches every tau_d1 steps, modes in turn (any k_{s+1} >= k_s + tau_d1 is allowed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsw_core.linalg import Array, quad, sqnorm


@dataclass(frozen=True)
class SupervisorSpec:
    """The supervisor's law, Q_p (m, n_x, n_x), mu, dwells tau_d1, tau_d2 [steps] and ||x|| threshold."""

    law: str  # "state" or "mixed"
    Q: Array  # (m, n_x, n_x)
    mu: float
    tau_d1: int
    tau_d2: int
    threshold: float


@dataclass
class SupervisorState:
    """Mode, strategy and last switch step, each int64 of batch shape."""

    mode: np.ndarray  # int64, batch shape
    strategy: np.ndarray  # int64: 1 or 2
    k_s: np.ndarray  # int64: last mode switch


def initial(spec: SupervisorSpec, mode0: int, shape: tuple[int, ...]) -> SupervisorState:
    """Step 0: mode0 everywhere, strategy 2 under the state law and 1 under the mixed law."""
    s0 = 2 if spec.law == "state" else 1
    return SupervisorState(mode=np.full(shape, mode0, np.int64), strategy=np.full(shape, s0, np.int64),
                           k_s=np.zeros(shape, np.int64))


def _state_target(spec: SupervisorSpec, x: Array, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(phi > 0, argmin_{q != p} x'Q_q x) for the current modes."""
    m = spec.Q.shape[0]
    v = np.stack([quad(x, spec.Q[q]) for q in range(m)], axis=-1)  # (..., m)
    own = np.take_along_axis(v, (mode - 1)[..., None], axis=-1)[..., 0]
    others = np.where(np.arange(1, m + 1) == mode[..., None], np.inf, v)
    best = np.argmin(others, axis=-1) + 1
    vmin = np.take_along_axis(others, (best - 1)[..., None], axis=-1)[..., 0]
    return own - spec.mu * vmin > 0.0, best


def step(spec: SupervisorSpec, st: SupervisorState, x: Array, k: int) -> SupervisorState:
    """Decide sigma(k) and the strategy at step k from the true state x(k)."""
    if k == 0:
        return st
    m = spec.Q.shape[0]
    mode, strategy, k_s = st.mode, st.strategy, st.k_s
    small = np.sqrt(sqnorm(x)) <= spec.threshold
    dwelt1 = (k - k_s) >= spec.tau_d1
    if spec.law == "mixed":
        to2 = (strategy == 1) & small & dwelt1
        to1 = (strategy == 2) & ~small
        time_switch = (strategy == 1) & ~to2 & dwelt1
        strategy = np.where(to2, 2, np.where(to1, 1, strategy))
    else:
        time_switch = np.zeros_like(small)
    phi_pos, target = _state_target(spec, x, mode)
    state_switch = (strategy == 2) & ((k - k_s) >= spec.tau_d2) & phi_pos
    new_mode = np.where(time_switch, mode % m + 1, np.where(state_switch, target, mode))
    switched = new_mode != mode
    return SupervisorState(mode=new_mode.astype(np.int64), strategy=np.asarray(strategy, np.int64),
                           k_s=np.where(switched, k, k_s).astype(np.int64))
