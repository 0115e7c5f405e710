"""Vectorized reference simulator: R runs x N steps of the attacked loop in numpy.

It calls the very functions the nodes call (attacks.Attacker, control.hold/feedback,
plant.step) on batched arrays, so run r here equals the graph run with run_index r.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from rsw_core import attacks, control, detect, monitor, noise, plant, supervisor, switching
from rsw_core.linalg import Array, sqnorm
from rsw_core.scenario import Scenario


@dataclass(frozen=True)
class Trajectories:
    """R runs x N steps of the loop; the shapes are per field, N+1 for what exists at k = N too."""

    x: Array  # (R, N+1, n_x)
    sigma: np.ndarray  # (R, N+1) plant mode, 1-based
    sigma_bar: np.ndarray  # (R, N) controller mode
    u: Array  # (R, N, n_u)
    alpha: np.ndarray  # (R, N) deception attempted
    beta: np.ndarray  # (R, N) DoS
    x_a: Array  # (R, N, n_x) injected value (valid where alpha)
    held: np.ndarray  # (R, N)
    strategy: np.ndarray  # (R, N+1): 1 feedback, 2 u = 0 (state-dependent switching)
    y: Array | None = None  # (R, N, n_x) the sensor's y(k) = x(k) + v(k); None without measurement noise

    @property
    def sensed(self) -> Array:
        """(R, N, n_x) what the sensor sent at steps 0..N-1 (the true state without measurement noise)."""
        return self.x[:, :-1] if self.y is None else self.y

    @property
    def received(self) -> Array:
        """(R, N, n_x) the value in the controller's packet (valid where delivered): x_a or y."""
        return np.where(self.alpha[..., None], self.x_a, self.sensed)

    def head(self, n: int) -> Trajectories:
        """Runs 0 .. n-1 (the same runs as a call with runs=n)."""
        cut: dict[str, Any] = {f.name: None if getattr(self, f.name) is None else getattr(self, f.name)[:n]
                               for f in fields(Trajectories)}
        return Trajectories(**cut)

    @staticmethod
    def concat(parts: list[Trajectories]) -> Trajectories:
        """Batches of runs (first_run = 0, b, 2b, ...) joined in run order: the same as one call for all runs."""
        def join(name: str) -> Any:
            arrays = [getattr(p, name) for p in parts]
            return None if any(a is None for a in arrays) else np.concatenate(arrays)  # y: None without noise

        return Trajectories(**{f.name: join(f.name) for f in fields(Trajectories)})

    @property
    def ms_x(self) -> Array:
        """E||x(k)||^2 over runs, k = 0..N."""
        return np.asarray(sqnorm(self.x).mean(axis=0), dtype=np.float64)

    @property
    def chi(self) -> Array:
        """The paper's ||chi(k)|| = ||sum_i x^i(k)|| / R."""
        return np.asarray(np.sqrt(sqnorm(self.x.sum(axis=0))) / self.x.shape[0], dtype=np.float64)


BLOCK_RUNS = 4096  # runs stepped together; a larger batch is stepped block by block (see simulate)


def simulate(sc: Scenario, runs: int = 1, steps: int | None = None, seed: int | None = None,
             first_run: int = 0) -> Trajectories:
    """R = ``runs`` runs (first_run, first_run + 1, ...) of ``steps`` steps: run r equals the graph's run r.

    Runs are independent (each has its own streams and every operation is elementwise over runs), so
    they are stepped BLOCK_RUNS at a time into one set of run-major outputs: the same numbers as one
    batch, with a block's draws and per-step arrays small enough to stay in cache, and a block's
    draws (40 % of one 10,000-run batch's memory) allocated once per block, not for all runs at once
    (first-touch page faults cost this VM 2 s of a 10,000 x 1,000 call, issue 15).
    """
    n_steps = sc.steps if steps is None else steps
    s = sc.seed if seed is None else seed
    R, n, m = runs, sc.n_x, sc.n_u
    out: dict[str, Any] = {
        "x": np.empty((R, n_steps + 1, n)), "u": np.empty((R, n_steps, m)), "x_a": np.empty((R, n_steps, n)),
        "y": np.empty((R, n_steps, n)) if sc.noise.measurement is not None else None,
        "sigma": np.empty((R, n_steps + 1), dtype=np.int64), "sigma_bar": np.empty((R, n_steps), dtype=np.int64),
        "alpha": np.empty((R, n_steps), dtype=bool), "beta": np.empty((R, n_steps), dtype=bool),
        "strategy": np.ones((R, n_steps + 1), dtype=np.int64),
    }
    for r0 in range(0, R, BLOCK_RUNS):
        r1 = min(R, r0 + BLOCK_RUNS)
        _block(sc, n_steps, s, first_run + r0, {k: None if v is None else v[r0:r1] for k, v in out.items()})
    return Trajectories(**out, held=out["beta"].copy())


def _block(sc: Scenario, n_steps: int, s: int, first_run: int, out: dict[str, Any]) -> None:
    """Runs first_run .. first_run + len(out["x"]) - 1, written into `out`'s run-major views."""
    R, n = out["x"].shape[0], sc.n_x
    x, u, x_a, y = out["x"], out["u"], out["x_a"], out["y"]
    sigma, sbar_all, alpha, beta, strategy = out["sigma"], out["sigma_bar"], out["alpha"], out["beta"], out["strategy"]
    draws = attacks.draw_batch(s, R, n_steps, n, first_run)
    attacker = attacks.Attacker(sc, draws)
    nz = noise.Noise(sc.noise, s, first_run, R, n_steps, n)
    sigma[...] = switching.time_schedule_batch(sc.switching, sc.n_modes, n_steps, s, R, first_run)

    sup = sc.supervisor_spec()
    strategy_law = sup is not None  # == sc.strategy_law, the decision control.step acts on
    st = supervisor.initial(sup, sc.switching.initial_mode, (R,)) if sup is not None else None

    # Run-major outputs, written a step at a time (strided); the loop itself works on contiguous per-step
    # arrays. One buffer per field: step-major buffers transposed at the end took twice the memory and a
    # quarter of the time at 10,000 x 1,000, in page faults and the transposing copy (issue 15).
    xk = np.broadcast_to(sc.x0, (R, n)).copy()
    x[:, 0] = xk
    xbar = np.broadcast_to(sc.xbar0, (R, n)).copy()
    sbar = sigma[:, 0].copy()
    strat_k = np.ascontiguousarray(strategy[:, 0])
    for k in range(n_steps + 1):
        if st is not None:
            st = supervisor.step(sup, st, xk, k)  # type: ignore[arg-type]
            sigma[:, k], strategy[:, k] = st.mode, st.strategy
            strat_k = np.ascontiguousarray(strategy[:, k])
        sk = np.ascontiguousarray(sigma[:, k])
        if k == n_steps:
            break
        yk = nz.sensed(k, sk, xk)  # the attacker sees (and replaces) what the sensor sends
        if y is not None:
            y[:, k] = yk
        ch = attacker.step(k, yk, sk)
        xbar, sbar, uk = control.step(sc.K, strategy_law, ch.delivered, ch.measured, sk, strat_k, xbar, sbar)
        xk = plant.step(sc.A, sc.B, sk, xk, uk, nz.process(k, sk))
        x[:, k + 1], u[:, k], x_a[:, k], sbar_all[:, k] = xk, uk, ch.x_a, sbar
        alpha[:, k], beta[:, k] = ch.alpha, ch.beta


def monitor_run(sc: Scenario, t: Trajectories) -> dict[str, np.ndarray]:
    """What the controller-side monitor publishes for each simulated run: (R, N) per status field."""
    return monitor.run(sc.monitor_spec(), sc.A, sc.B, ~t.beta, t.received, t.sigma[:, :-1], t.u)


def detector_run(sc: Scenario, t: Trajectories) -> dict[str, np.ndarray] | None:
    """What the controller-hosted detector publishes for each simulated run: (R, N) per status field."""
    det = sc.detector_spec()
    if det is None:
        return None
    model = detect.ResidualModel.of(sc)
    z, tested = detect.residuals(model, ~t.beta, t.received, t.sigma[:, :-1], t.u)
    tr = detect.run(det, z, tested)
    return {"tested": tr.tested, "z": tr.z, "statistic": tr.statistic, "defined": tr.defined, "alarm": tr.alarm,
            "threshold": np.full(tr.z.shape, det.threshold)}
