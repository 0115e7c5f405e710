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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """A failed graph test runs once more (pytest-rerunfailures), and says so: R in the progress
    line, `RERUN` in the summary (pytest.ini's -rfER), so a CI log still shows every first failure.

    Graph tests start real node processes over real DDS on a 2-core machine; CI has caught real
    races with them (each since fixed in the code), and one more attempt keeps a single late
    scheduler slice from rejecting a whole submission while the log keeps the evidence. Unit tests
    are deterministic and never rerun.
    """
    for item in items:
        if "integration" in item.path.parts and item.get_closest_marker("flaky") is None:
            item.add_marker(pytest.mark.flaky(reruns=1))


_FIRST_FAILURES: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.outcome == "rerun":  # type: ignore[comparison-overlap]  # pytest-rerunfailures sets it
        _FIRST_FAILURES.append((report.nodeid, report.longreprtext))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """The failure that caused each rerun, in full: a passing rerun must not hide why the first failed."""
    for nodeid, text in _FIRST_FAILURES:
        terminalreporter.section(f"first attempt of {nodeid} (rerun)", sep="-")
        terminalreporter.write_line(text[-6000:])
