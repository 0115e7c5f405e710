"""Shared test set-up: the checkout root and a helper that runs the real `rsw` command."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RSW = ROOT / "scripts" / "rsw"


def rsw(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(RSW), *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
