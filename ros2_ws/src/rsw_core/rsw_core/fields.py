"""Scenario field checkers: one message per mistake, naming the dotted field, what was wrong and what is allowed.

Shared by the scenario parser and the attack-model plug-ins (rsw_core.attack_models), which validate
their own blocks of the file; both raise ScenarioError, which the CLI maps to exit code 2.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rsw_core.linalg import Array


class ScenarioError(ValueError):
    """A scenario field is wrong; ``field`` is its dotted path."""

    def __init__(self, field_path: str, message: str) -> None:
        super().__init__(f"scenario field '{field_path}': {message}")
        self.field = field_path


def keys(data: Any, where: str, allowed: set[str], required: set[str]) -> dict[str, Any]:
    """The mapping at `where`, after checking it has only `allowed` keys and every `required` one."""
    if not isinstance(data, dict):
        raise ScenarioError(where or "<top>", f"must be a mapping, got {type(data).__name__}")
    for key in data:
        if key not in allowed:
            hint = ", ".join(sorted(allowed))
            raise ScenarioError(join(where, str(key)), f"unknown key; allowed keys here: {hint}")
    for key in sorted(required):
        if key not in data:
            raise ScenarioError(join(where, key), "is required but missing")
    return data


def join(where: str, key: str) -> str:
    """The dotted path of `key` inside `where`."""
    return f"{where}.{key}" if where else key


def number(value: Any, where: str, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False) -> float:
    """A finite number (not a bool) in [lo, hi], or (lo, hi] with lo_open."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(where, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(where, f"must be finite, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        rng = f"({lo}, {hi if hi is not None else 'inf'}]" if lo_open else f"[{lo}, {hi if hi is not None else 'inf'}]"
        raise ScenarioError(where, f"must be in {rng}, got {value!r}")
    if hi is not None and v > hi:
        raise ScenarioError(where, f"must be in [{lo}, {hi}], got {value!r}")
    return v


def integer(value: Any, where: str, lo: int, hi: int | None = None) -> int:
    """An integer (not a bool) in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(where, f"must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        raise ScenarioError(where, f"must be an integer in [{lo}, {hi if hi is not None else 'inf'}], got {value}")
    return int(value)


def boolean(value: Any, where: str) -> bool:
    """A YAML true/false (no 0/1 or strings)."""
    if not isinstance(value, bool):
        raise ScenarioError(where, f"must be true or false, got {value!r}")
    return value


def choice(value: Any, where: str, allowed: tuple[str, ...]) -> str:
    """One of `allowed`."""
    if value not in allowed:
        raise ScenarioError(where, f"must be one of {', '.join(allowed)}; got {value!r}")
    return str(value)


def vector(value: Any, where: str, n: int | None = None) -> Array:
    """(n,) float64 from a non-empty list of numbers, of length n when given."""
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list of numbers, got {value!r}")
    arr = np.array([number(v, f"{where}[{i}]") for i, v in enumerate(value)], dtype=np.float64)
    if n is not None and arr.shape[0] != n:
        raise ScenarioError(where, f"must have length n_x = {n}, got {arr.shape[0]}")
    return arr


def matrix(value: Any, where: str, rows: int | None, cols: int | None) -> Array:
    """(rows, cols) float64 from a list of equal-length rows of numbers."""
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list of rows, got {value!r}")
    out = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or not row:
            raise ScenarioError(f"{where}[{i}]", f"must be a non-empty list of numbers, got {row!r}")
        out.append([number(v, f"{where}[{i}][{j}]") for j, v in enumerate(row)])
    widths = {len(r) for r in out}
    if len(widths) != 1:
        raise ScenarioError(where, f"rows have different lengths {sorted(widths)}")
    arr = np.array(out, dtype=np.float64)
    if rows is not None and arr.shape[0] != rows:
        raise ScenarioError(where, f"must have {rows} rows, got {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        raise ScenarioError(where, f"must have {cols} columns, got {arr.shape[1]}")
    return arr


def per_mode(value: Any, where: str, m: int | None, rows: int | None, cols: int | None,
              what: str) -> Array:
    """(m, rows, cols) float64: one matrix per mode, all of one shape."""
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list with one {what} per mode")
    if m is not None and len(value) != m:
        raise ScenarioError(where, f"must list one {what} per mode ({m} modes, from system.A), got {len(value)}")
    mats = [matrix(v, f"{where}[{i}]", rows, cols) for i, v in enumerate(value)]
    shapes = {a.shape for a in mats}
    if len(shapes) != 1:
        raise ScenarioError(where, f"all modes must have the same shape, got {sorted(shapes)}")
    return np.stack(mats)
