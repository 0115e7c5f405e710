"""Vectorized reference simulator: R runs x N steps of the attacked loop in numpy.

It calls the very functions the nodes call (attacks.Attacker, control.hold/feedback,
plant.step) on batched arrays, so run r here equals the graph run with run_index r.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsw_core import attacks, control, monitor, plant, supervisor, switching
from rsw_core.linalg import Array, sqnorm
from rsw_core.scenario import Scenario


@dataclass(frozen=True)
class Trajectories:
    x: Array  # (R, N+1, n_x)
    sigma: np.ndarray  # (R, N+1) plant mode, 1-based
    sigma_bar: np.ndarray  # (R, N) controller mode
    u: Array  # (R, N, n_u)
    alpha: np.ndarray  # (R, N) deception attempted
    beta: np.ndarray  # (R, N) DoS
    x_a: Array  # (R, N, n_x) injected value (valid where alpha)
    held: np.ndarray  # (R, N)
    strategy: np.ndarray  # (R, N+1): 1 feedback, 2 u = 0 (state-dependent switching)

    @property
    def ms_x(self) -> Array:
        """E||x(k)||^2 over runs, k = 0..N."""
        return sqnorm(self.x).mean(axis=0)

    @property
    def chi(self) -> Array:
        """The paper's ||chi(k)|| = ||sum_i x^i(k)|| / R."""
        return np.sqrt(sqnorm(self.x.sum(axis=0))) / self.x.shape[0]


def simulate(sc: Scenario, runs: int = 1, steps: int | None = None, seed: int | None = None,
             first_run: int = 0) -> Trajectories:
    n_steps = sc.steps if steps is None else steps
    s = sc.seed if seed is None else seed
    R, n, m = runs, sc.n_x, sc.n_u
    draws = attacks.draw_batch(s, R, n_steps, n, first_run)
    attacker = attacks.Attacker(sc, draws)
    sigma = switching.time_schedule_batch(sc.switching, sc.n_modes, n_steps, s, R, first_run)

    x = np.empty((R, n_steps + 1, n))
    u = np.empty((R, n_steps, m))
    x_a = np.empty((R, n_steps, n))
    sbar_all = np.empty((R, n_steps), dtype=np.int64)
    alpha = np.empty((R, n_steps), dtype=bool)
    beta = np.empty((R, n_steps), dtype=bool)

    sup = sc.supervisor_spec()
    strategy = np.ones((R, n_steps + 1), dtype=np.int64)
    st = supervisor.initial(sup, sc.switching.initial_mode, (R,)) if sup is not None else None

    x[:, 0] = sc.x0
    xbar = np.broadcast_to(sc.xbar0, (R, n)).copy()
    sbar = sigma[:, 0].copy()
    for k in range(n_steps + 1):
        xk = x[:, k]
        if st is not None:
            st = supervisor.step(sup, st, xk, k)  # type: ignore[arg-type]
            sigma[:, k], strategy[:, k] = st.mode, st.strategy
        if k == n_steps:
            break
        ch = attacker.step(k, xk, sigma[:, k])
        xbar, sbar = control.hold(ch.delivered, ch.measured, sigma[:, k], xbar, sbar)
        if st is None:
            uk = control.feedback(sc.K, sbar, xbar)
        else:
            uk = control.switched_feedback(sc.K, strategy[:, k], ch.delivered, ch.measured, sbar)
        x[:, k + 1] = plant.step(sc.A, sc.B, sigma[:, k], xk, uk)
        u[:, k], x_a[:, k], sbar_all[:, k] = uk, ch.x_a, sbar
        alpha[:, k], beta[:, k] = ch.alpha, ch.beta
    return Trajectories(x=x, sigma=sigma, sigma_bar=sbar_all, u=u, alpha=alpha, beta=beta,
                        x_a=x_a, held=beta.copy(), strategy=strategy)


def monitor_run(sc: Scenario, t: Trajectories) -> dict[str, np.ndarray]:
    """What the controller-side monitor publishes for each simulated run: (R, N) per status field."""
    delivered = ~t.beta
    y = np.where(t.alpha[..., None], t.x_a, t.x[:, :-1])
    return monitor.run(sc.monitor_spec(), sc.A, sc.B, delivered, y, t.sigma[:, :-1], t.u)
