"""Plant-side time-dependent switching signals (dwell time, periodic or random)."""

from __future__ import annotations

import numpy as np

from rsw_core.rng import Stream, stream
from rsw_core.scenario import SwitchingSpec

IntArray = np.ndarray


def _next_mode(current: int, n_modes: int, g: np.random.Generator | None) -> int:
    if n_modes == 1:
        return current
    if g is None or n_modes == 2:
        return current % n_modes + 1
    others = [p for p in range(1, n_modes + 1) if p != current]
    return int(others[int(g.integers(len(others)))])


def time_schedule(spec: SwitchingSpec, n_modes: int, steps: int, seed: int, run_index: int) -> IntArray:
    """sigma(k) for k = 0..steps (1-based modes), every interval at least spec.dwell long.

    periodic: modes in turn, every `dwell` steps. random: interval lengths uniform in
    [dwell, dwell_max], next mode uniform among the other modes.
    """
    g = stream(seed, run_index, Stream.SWITCHING) if spec.kind == "random" else None
    sigma = np.empty(steps + 1, dtype=np.int64)
    k, mode = 0, spec.initial_mode
    while k <= steps:
        length = spec.dwell if g is None else int(g.integers(spec.dwell, (spec.dwell_max or spec.dwell) + 1))
        sigma[k:k + length] = mode
        k += length
        mode = _next_mode(mode, n_modes, g)
    return sigma


def time_schedule_batch(spec: SwitchingSpec, n_modes: int, steps: int, seed: int, runs: int,
                        first_run: int = 0) -> IntArray:
    """(runs, steps+1) sigma: periodic schedules are one schedule repeated, random ones per run."""
    if spec.kind == "periodic":
        one = time_schedule(spec, n_modes, steps, seed, first_run)
        return np.broadcast_to(one, (runs, steps + 1)).copy()
    return np.stack([time_schedule(spec, n_modes, steps, seed, first_run + r) for r in range(runs)])
