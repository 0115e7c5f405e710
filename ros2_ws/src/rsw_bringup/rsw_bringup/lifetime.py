"""A process that must not outlive the one that started it, even when that one is SIGKILLed."""

from __future__ import annotations

import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with(parent: int) -> None:
    """SIGKILL this process when its parent dies (even SIGKILLed, even while we are stopped); exit now if
    `parent` already has.

    Only SIGKILL ends a stopped process, and a process left stopped is a process left behind. The
    kernel ties this to the thread that started us, which must live as long as its process (rsw
    starts nodes and the writer process from the main thread). `parent` is the process we must not
    outlive; a wrapper that forks (a command prefix) may stand between it and us.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    try:  # it may have died before the prctl took effect
        os.kill(parent, 0)
    except ProcessLookupError:
        os._exit(1)
