"""Shared test set-up: the checkout root and a helper that runs the real `rsw` command."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
RSW = ROOT / "scripts" / "rsw"


def rsw(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(RSW), *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def scenario_with(name: str, **over: object) -> Any:
    """A built-in scenario with fields replaced: section__field=value, or section=value."""
    from rsw_core import scenario

    data = scenario.load(name).to_dict()
    for key, value in over.items():
        section, _, fld = key.partition("__")
        if fld:
            data[section][fld] = value
        else:
            data[section] = value
    return scenario.from_dict(data)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
