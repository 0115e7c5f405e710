"""Fast DDS shared-memory files in /dev/shm: find the stale ones and remove only those.

Fast DDS's SHM transport gives each participant a segment `fastrtps_<16 hex>` and each port a
queue `fastrtps_port<N>` with a named mutex `sem.fastrtps_port<N>_mutex`; each segment and
port has lock files (`_el`, `_sl`) that every live user holds flock'ed. The port numbers are
not per ROS domain (7000, 7001, ... are shared by every run on the machine), so files a
crashed run leaves behind can block the start of any later run. A participant killed with
SIGKILL cannot remove its files; `fastdds shm clean` removes those whose lock files are free.

The named mutexes are POSIX semaphores, and glibc's sem_open creates one as a temporary
`sem.XXXXXX` (6 random letters and digits) that it then links to the real name: a participant
killed inside sem_open leaves that temporary behind (one was found after the fault tests, which
SIGKILL nodes). Such a file is a group of its own here, under the same rules.

Here a group of files (a segment or a port, with its lock files and mutex) is stale only
when all of these hold, so that no file of a live run is ever touched, whatever checkout or
program started it:
  - no live process maps or holds open any file of the group (/proc/*/maps, /proc/*/fd);
  - no lock file of the group is flock'ed (tested only after the first check passed, so a
    live participant's lock is never contended);
  - every file of the group was last changed at least MIN_AGE_S ago (a participant that is
    creating or re-creating the group right now has not locked or mapped it yet); each
    file's age is checked again right before it is unlinked.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from collections.abc import Iterable
from pathlib import Path

SHM = Path("/dev/shm")
PREFIXES = ("fastrtps_", "sem.fastrtps_")
MIN_AGE_S = 5.0
_GROUP = re.compile(r"^(?:sem\.)?(fastrtps_(?:port\d+|[0-9a-z]{16}))(?:_el|_sl|_mutex)?$")
_SEM_TEMP = re.compile(r"^sem\.[A-Za-z0-9]{6}$")  # glibc sem_open's mktemp("sem.XXXXXX") before its link


def files() -> set[str]:
    """Names of the Fast DDS files (and sem_open temporaries) in /dev/shm."""
    try:
        return {p.name for p in SHM.iterdir() if p.name.startswith(PREFIXES) or _SEM_TEMP.match(p.name)}
    except OSError:
        return set()


def group_of(name: str) -> str | None:
    """The segment or port a file belongs to (`fastrtps_port7001`, `fastrtps_<id>`), None if unknown.

    A sem_open temporary (`sem.XXXXXX`) is its own group.
    """
    if _SEM_TEMP.match(name):
        return name
    m = _GROUP.match(name)
    return m.group(1) if m else None


def in_use() -> set[str]:
    """Fast DDS shm files some live process maps or holds open (any user, any program)."""
    used: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    used.add(line.rsplit("/", 1)[-1].replace(" (deleted)", ""))
            for fd in (proc / "fd").iterdir():
                try:
                    target = os.readlink(fd)
                except OSError:
                    continue
                if target.startswith("/dev/shm/"):
                    used.add(target.rsplit("/", 1)[-1])
        except OSError:
            continue  # the process ended while we looked, or is not ours to read
    return used


def _locked(path: Path) -> bool:
    """Whether some process holds a flock on `path` (Fast DDS's own liveness test)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # closing releases our test lock
    return False


def _old(path: Path, now: float, min_age_s: float) -> bool:
    try:
        st = path.stat()
    except OSError:
        return False
    return now - max(st.st_mtime, st.st_ctime) >= min_age_s


def _classify(names: Iterable[str] | None, min_age_s: float) -> tuple[dict[str, list[str]], set[str]]:
    """(stale groups with their files, groups nobody uses or locks that are still younger than min_age_s)."""
    names = files() if names is None else set(names)
    groups: dict[str, list[str]] = {}
    for n in names:
        g = group_of(n)
        if g is not None:
            groups.setdefault(g, []).append(n)
    used = in_use()
    now = time.time()
    stale: dict[str, list[str]] = {}
    young: set[str] = set()
    for g, members in groups.items():
        if any(m in used for m in members):
            continue
        if not all(_old(SHM / m, now, min_age_s) for m in members):
            young.add(g)  # not lock-tested: a participant creating it now must never meet our lock
            continue
        if any(_locked(SHM / m) for m in members if m.endswith(("_el", "_sl"))):
            continue
        stale[g] = sorted(members)
    return stale, young


def stale_groups(names: Iterable[str] | None = None, min_age_s: float = MIN_AGE_S) -> dict[str, list[str]]:
    """Groups whose files no live process uses, none locked, all older than min_age_s."""
    return _classify(names, min_age_s)[0]


def remove_stale(min_age_s: float = MIN_AGE_S, names: Iterable[str] | None = None) -> list[str]:
    """Remove every stale group's files (among `names`, default all); returns the names removed.

    The data files go first and the lock files last, so an interrupted clean-up leaves a group
    that the next one still recognizes.
    """
    return _remove(stale_groups(names, min_age_s=min_age_s), min_age_s)


def _remove(stale: dict[str, list[str]], min_age_s: float) -> list[str]:
    removed: list[str] = []
    for members in stale.values():
        now = time.time()
        for m in sorted(members, key=lambda n: n.endswith(("_el", "_sl"))):
            path = SHM / m
            if not _old(path, now, min_age_s):
                break  # re-created since we looked: a live participant owns the group now
            try:
                path.unlink()
                removed.append(m)
            except OSError:
                pass
    return removed


def settle(min_age_s: float = MIN_AGE_S, poll_s: float = 0.2) -> list[str]:
    """Remove the stale groups, and wait for the unused young ones to age into stale (at most min_age_s).

    A run killed a moment ago leaves groups too young for remove_stale, so they would survive
    the next run that starts or ends right after it. A group that another participant is
    creating right now is young and unused only for the few milliseconds before it maps and
    locks it, so the wait ends at once for those; it lasts up to min_age_s only when a run
    really died within the last min_age_s.
    """
    deadline = time.monotonic() + min_age_s + poll_s
    removed: list[str] = []
    while True:
        stale, young = _classify(None, min_age_s)
        removed += _remove(stale, min_age_s)
        if not young or time.monotonic() >= deadline:
            return removed
        time.sleep(poll_s)
