"""The switching laws side by side: the same seeded runs of the reference simulator under each law."""

from __future__ import annotations

from typing import Any

import numpy as np

from rsw_core import scenario as scn
from rsw_core.linalg import sqnorm
from rsw_core.simulate import simulate


def compare(sc: scn.Scenario, laws: list[str], runs: int, reach: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for law in laws:
        tr = simulate(sc.with_overrides(law=law), runs=runs)
        norms = np.sqrt(sqnorm(tr.x))  # (R, N+1)
        below = norms <= reach
        # first k from which the run stays below `reach` for good
        stays = np.flip(np.cumprod(np.flip(below, axis=1), axis=1), axis=1).astype(bool)
        first = np.where(stays.any(axis=1), np.argmax(stays, axis=1), -1)
        switches = (np.diff(tr.sigma, axis=1) != 0).sum(axis=1)
        strat = (np.diff(tr.strategy, axis=1) != 0).sum(axis=1)
        out[law] = {
            "ms_x": tr.ms_x.tolist(),
            "chi": tr.chi.tolist(),
            "mode_switches_mean": float(switches.mean()),
            "strategy_changes_mean": float(strat.mean()),
            "final_ms_x": float(tr.ms_x[-1]),
            "reach_norm": reach,
            "time_to_reach_mean_steps": float(first[first >= 0].mean()) if (first >= 0).any() else None,
            "runs_reaching": int((first >= 0).sum()),
            "max_abs_u_in_strategy2": float(np.abs(tr.u[tr.strategy[:, :-1] == 2]).max())
            if (tr.strategy[:, :-1] == 2).any() else None,
        }
    return out
