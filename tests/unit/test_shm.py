"""rsw_bringup.shm without /dev/shm: file names to groups, and the stale test on real files in a temp dir.

shm.SHM is pointed at tmp_path, so nothing here can touch a live run's files; the processes' maps
and fds (shm.in_use) only ever name /dev/shm, so these files are never "in use" and the tests cover
the age and lock rules. The /dev/shm cases themselves are tests/integration/test_shm_clean.py.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from rsw_bringup import shm

PORT = "fastrtps_port97001"
PORT_FILES = [PORT, f"{PORT}_el", f"{PORT}_sl", f"sem.{PORT}_mutex"]
SEGMENT = "fastrtps_14cf89d9560c6883"
SEGMENT_FILES = [SEGMENT, f"{SEGMENT}_el", f"{SEGMENT}_sl"]


@pytest.mark.parametrize(("name", "group"), [
    ("fastrtps_port7001", "fastrtps_port7001"),
    ("fastrtps_port7001_el", "fastrtps_port7001"),
    ("fastrtps_port7001_sl", "fastrtps_port7001"),
    ("sem.fastrtps_port7001_mutex", "fastrtps_port7001"),
    ("fastrtps_14cf89d9560c6883", "fastrtps_14cf89d9560c6883"),
    ("fastrtps_14cf89d9560c6883_el", "fastrtps_14cf89d9560c6883"),
    ("sem.fastrtps_14cf89d9560c6883_mutex", "fastrtps_14cf89d9560c6883"),
    ("sem.E2Dkda", "sem.E2Dkda"),  # glibc sem_open's temporary: a group of its own
])
def test_each_file_belongs_to_its_segment_or_port(name: str, group: str) -> None:
    assert shm.group_of(name) == group


@pytest.mark.parametrize("name", [
    "lttng-ust-wait-6",
    "fastrtps_port",  # no port number
    "fastrtps_portx7001",
    "fastrtps_14cf89d9560c688",  # 15 characters: not a segment id
    "fastrtps_14cf89d9560c68831",  # 17
    "fastrtps_port7001_xl",  # not a lock file suffix
    "xfastrtps_port7001",
    "fastrtps_port7001_el.bak",
    "sem.E2Dkd",  # 5 characters: no mktemp name
    "sem.mp-ab12cd34",  # Python multiprocessing's, not ours
    "sem.E2Dk_a",
])
def test_names_fast_dds_does_not_make_belong_to_no_group(name: str) -> None:
    """An unknown name is never grouped, so never removed."""
    assert shm.group_of(name) is None


@pytest.fixture
def shm_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    monkeypatch.setattr(shm, "SHM", tmp_path)
    for name in [*PORT_FILES, *SEGMENT_FILES, "unrelated"]:
        (tmp_path / name).write_bytes(b"\0" * 64)
    yield tmp_path


def test_files_lists_only_fast_dds_names(shm_dir: Path) -> None:
    assert shm.files() == {*PORT_FILES, *SEGMENT_FILES}


def test_unlocked_old_groups_are_stale_with_all_their_files(shm_dir: Path) -> None:
    assert shm.stale_groups(min_age_s=0) == {PORT: sorted(PORT_FILES), SEGMENT: sorted(SEGMENT_FILES)}


def test_young_groups_are_not_stale(shm_dir: Path) -> None:
    """A file changed within min_age_s may belong to a participant that has not locked it yet."""
    assert shm.stale_groups(min_age_s=3600) == {}
    assert shm._classify(None, 3600) == ({}, {PORT, SEGMENT})


def test_a_group_with_a_locked_lock_file_is_kept(shm_dir: Path) -> None:
    """Fast DDS's own liveness test: a live participant holds its _el/_sl flock'ed."""
    fd = os.open(shm_dir / f"{PORT}_sl", os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
        assert shm.stale_groups(min_age_s=0) == {SEGMENT: sorted(SEGMENT_FILES)}
    finally:
        os.close(fd)
    assert PORT in shm.stale_groups(min_age_s=0)  # released: stale again


def test_only_the_names_given_are_considered(shm_dir: Path) -> None:
    assert shm.stale_groups([f"{PORT}_el", "unrelated"], min_age_s=0) == {PORT: [f"{PORT}_el"]}


def test_remove_stale_takes_data_files_first_and_lock_files_last(shm_dir: Path) -> None:
    """An interrupted clean-up must leave the lock files, which keep the group recognizable."""
    assert shm_dir == shm.SHM
    removed = shm.remove_stale(min_age_s=0, names=PORT_FILES)
    assert removed == [PORT, f"sem.{PORT}_mutex", f"{PORT}_el", f"{PORT}_sl"]
    assert sorted(p.name for p in shm_dir.iterdir()) == sorted([*SEGMENT_FILES, "unrelated"])


def test_a_group_re_created_since_it_was_found_stale_is_left_alone(shm_dir: Path) -> None:
    """_remove checks each file's age again right before unlinking it."""
    assert shm_dir == shm.SHM
    assert shm._remove({PORT: sorted(PORT_FILES)}, min_age_s=3600) == []
    assert all((shm_dir / n).exists() for n in PORT_FILES)


def test_an_unused_sem_open_temporary_is_stale_once_old(shm_dir: Path) -> None:
    """A participant killed inside sem_open leaves glibc's sem.XXXXXX behind: removed by the age rule."""
    temp = shm_dir / "sem.E2Dkda"
    temp.write_bytes(b"\0" * 32)
    assert "sem.E2Dkda" in shm.files()
    assert shm.stale_groups(["sem.E2Dkda"], min_age_s=3600) == {}  # young: maybe being created right now
    assert shm.stale_groups(["sem.E2Dkda"], min_age_s=0) == {"sem.E2Dkda": ["sem.E2Dkda"]}
    assert shm.remove_stale(min_age_s=0, names=["sem.E2Dkda"]) == ["sem.E2Dkda"] and not temp.exists()
