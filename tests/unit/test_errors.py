"""rsw_cli.errors: every layer's error maps to one exit code, and the message says which flag or field."""

from __future__ import annotations

import argparse
import signal

import pytest

from rsw_analysis.inspect_run import InspectError
from rsw_bringup.launcher import Interrupted, RunError
from rsw_cli import errors
from rsw_cli.cli import dispatch
from rsw_core.scenario import ScenarioError


@pytest.mark.parametrize(("exc", "code"), [
    (errors.UsageError("--runs", "must be >= 1"), errors.EXIT_USAGE),
    (ScenarioError("attack.gamma", "must be >= 0"), errors.EXIT_USAGE),
    (InspectError("not an MCAP file"), errors.EXIT_USAGE),
    (RunError("node plant died"), errors.EXIT_FAIL),
    (Interrupted(signal.SIGTERM), 128 + signal.SIGTERM),
    (KeyboardInterrupt(), 130),
])
def test_exit_codes(exc: BaseException, code: int) -> None:
    assert errors.exit_code(exc) == code


def test_unknown_errors_are_not_swallowed() -> None:
    with pytest.raises(ZeroDivisionError):
        errors.exit_code(ZeroDivisionError())


def test_usage_error_names_the_flag() -> None:
    e = errors.UsageError("--plot", "must name a .png file, got 'a.jpg'")
    assert str(e) == "--plot: must name a .png file, got 'a.jpg'" and e.flag == "--plot"
    assert str(errors.UsageError("whole message")) == "whole message"


def test_dispatch_reports_once_and_returns_the_code(capsys: pytest.CaptureFixture[str]) -> None:
    def bad(_: argparse.Namespace) -> int:
        raise ScenarioError("switching.dwell", "must be >= 1")

    rc = dispatch("demo", argparse.Namespace(func=bad))
    err = capsys.readouterr().err
    assert rc == 2 and err == "rsw demo: error: scenario field 'switching.dwell': must be >= 1\n"
