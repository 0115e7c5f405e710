"""The stale-file test of rsw_bringup.shm on files this test makes (names no Fast DDS uses)."""

from __future__ import annotations

import fcntl
import mmap
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from rsw_bringup import shm


@pytest.fixture
def port() -> Iterator[str]:
    """A fake port group fastrtps_port9<random> with its lock file and mutex, removed afterwards."""
    name = f"fastrtps_port9{uuid.uuid4().int % 10**8:08d}"
    files = [shm.SHM / name, shm.SHM / f"{name}_el", shm.SHM / f"sem.{name}_mutex"]
    for f in files:
        f.write_bytes(b"\0" * 64)
    yield name
    for f in files:
        f.unlink(missing_ok=True)


def present(name: str) -> bool:
    return (shm.SHM / name).exists()


def group(port: str) -> set[str]:
    return {port, f"{port}_el", f"sem.{port}_mutex"}


def test_a_locked_group_is_kept(port: str) -> None:
    fd = os.open(shm.SHM / f"{port}_el", os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)  # what a live Fast DDS participant holds
        assert port not in shm.stale_groups(group(port), min_age_s=0)
        shm.remove_stale(min_age_s=0, names=group(port))
        assert present(port) and present(f"sem.{port}_mutex")
    finally:
        os.close(fd)


def test_a_mapped_group_is_kept(port: str) -> None:
    with open(shm.SHM / port, "r+b") as f, mmap.mmap(f.fileno(), 64):
        assert port in shm.in_use()
        shm.remove_stale(min_age_s=0, names=group(port))
        assert present(port) and present(f"{port}_el")


def test_a_young_group_is_kept_and_an_abandoned_one_removed(port: str) -> None:
    assert shm.remove_stale(names=group(port)) == []  # default age limit: just made, so kept
    assert present(port)
    assert set(shm.remove_stale(min_age_s=0, names=group(port))) == group(port)
    assert not any(present(n) for n in group(port))


def test_group_names() -> None:
    assert shm.group_of("sem.fastrtps_port7001_mutex") == "fastrtps_port7001"
    assert shm.group_of("fastrtps_port7001_el") == "fastrtps_port7001"
    assert shm.group_of("fastrtps_14cf89d9560c6883_el") == "fastrtps_14cf89d9560c6883"
    assert shm.group_of("lttng-ust-wait-6") is None
    assert Path(shm.SHM).is_dir()
