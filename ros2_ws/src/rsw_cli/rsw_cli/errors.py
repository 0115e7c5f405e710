"""Exit codes and the one map from each layer's error to them.

Each layer raises its own error class (rosbags' pattern): `ScenarioError` (a scenario field, core),
`RunError`/`Interrupted` (the runtime), `InspectError`/`RecoverError` (reading recorded runs),
`UsageError` (a command-line flag, here). Only the command line turns them into a message and an
exit code, and only here, so `rsw <cmd>` says the same thing the same way for every command.
"""

from __future__ import annotations

import sys
from typing import NoReturn

EXIT_OK = 0
"""The command did what was asked (for `design`/`sweep`: feasible and certified)."""
EXIT_FAIL = 1
"""A run failed or ended incomplete; its file (if any) is finalized and says so."""
EXIT_USAGE = 2
"""Bad input: a flag or a scenario field; nothing was started, no file was written."""
EXIT_INFEASIBLE = 3
"""`rsw design`/`sweep`: the LMIs are infeasible (or the certificate failed)."""
EXIT_SIGNAL_BASE = 128
"""A run ended by signal N exits 128 + N (130 for SIGINT, 143 for SIGTERM)."""


class UsageError(ValueError):
    """A command-line flag is wrong (exit 2); ``flag`` is the flag as the user typed it.

    Args:
        flag: the option, e.g. ``--runs``, or '' when the message names it already.
        message: what was wrong and what is allowed.
    """

    def __init__(self, flag: str, message: str = "") -> None:
        if not message:  # UsageError("whole message")
            flag, message = "", flag
        super().__init__(f"{flag}: {message}" if flag else message)
        self.flag = flag


def usage_errors() -> tuple[type[Exception], ...]:
    """Every error class that means bad input (exit 2), from every layer."""
    from rsw_analysis.cluster import ClusterError
    from rsw_analysis.inspect_run import InspectError
    from rsw_analysis.recover import RecoverError
    from rsw_core.scenario import ScenarioError

    return (UsageError, ScenarioError, InspectError, RecoverError, ClusterError)


def handled_errors() -> tuple[type[Exception], ...]:
    """Every error class the command line reports as a message and an exit code (never a traceback)."""
    from rsw_analysis.montecarlo import StudyInterrupted
    from rsw_bringup.launcher import RunError

    return (*usage_errors(), RunError, StudyInterrupted)


def exit_code(exc: BaseException) -> int:
    """The exit code of an error that reached the command line."""
    from rsw_analysis.montecarlo import StudyInterrupted
    from rsw_bringup.launcher import Interrupted, RunError

    if isinstance(exc, (Interrupted, StudyInterrupted)):
        return EXIT_SIGNAL_BASE + exc.signum
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_SIGNAL_BASE + 2
    if isinstance(exc, usage_errors()):
        return EXIT_USAGE
    if isinstance(exc, RunError):
        return EXIT_FAIL
    raise exc


def report(command: str, exc: BaseException) -> int:
    """Print `rsw <command>: error: <message>` on stderr and return the exit code."""
    code = exit_code(exc)
    if not isinstance(exc, KeyboardInterrupt):
        print(f"rsw {command}: error: {exc}", file=sys.stderr)
    return code


def quiet_broken_pipe() -> NoReturn:
    """Output piped into `head` ended: stop quietly, as the shell's own tools do."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)  # Python's own advice: no second error at exit
    os.dup2(devnull, sys.stdout.fileno())
    sys.exit(EXIT_OK)
