"""The report's display downsampling keeps every bucket's extremes (a one-step spike stays visible)."""

from __future__ import annotations

import numpy as np

from rsw_tools.report import BUCKETS, minmax_indices


def test_small_series_are_kept_whole() -> None:
    assert minmax_indices(np.arange(10.0)[:, None]).tolist() == list(range(10))


def test_every_bucket_keeps_its_min_and_max_of_every_column() -> None:
    rng = np.random.default_rng(3)
    n = 100_001
    v = rng.normal(size=(n, 3))
    v[54_321, 1] = 50.0  # a spike in one step of one column
    v[777, 2] = np.nan  # gaps never win a bucket
    idx = minmax_indices(v)
    assert idx[0] == 0 and idx[-1] == n - 1 and np.all(np.diff(idx) > 0)
    assert len(idx) <= 2 * 3 * BUCKETS + 2 and 54_321 in idx and 777 not in idx
    w = int(np.ceil(n / BUCKETS))
    for j in range(3):
        for b in range(0, n, w):
            seg = v[b:b + w, j]
            kept = v[idx[(idx >= b) & (idx < b + w)], j]
            assert np.nanmax(kept) == np.nanmax(seg) and np.nanmin(kept) == np.nanmin(seg)
