"""Seeded random streams: one seed fixes every draw of a run.

Each (seed, run index, purpose) gets its own stream, so adding a consumer of randomness
in one place never shifts the draws of another, and run r of a Monte Carlo batch is the
same run whether it is simulated alone, in a batch, or through the node graph.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Stream(IntEnum):
    """The purpose of a stream: one independent sequence per consumer of randomness."""

    ATTACK = 1
    SWITCHING = 2
    NOISE = 3  # process and measurement noise (rsw_core.noise)
    CALIBRATION = 4  # detector thresholds calibrated by simulation (rsw_core.detect)


def stream(seed: int, run_index: int, purpose: Stream) -> np.random.Generator:
    """The generator of (seed, run_index, purpose); the same triple always gives the same draws."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, run_index, int(purpose)])))
