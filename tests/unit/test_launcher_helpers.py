"""rsw_bringup.launcher's helpers that need no node: namespaces, the log folder, domain leases, the
nodes' environment. Leases are taken in a temp dir (launcher.LOCK_DIR), never in the machine's shared one."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

import pytest
from rclpy.exceptions import InvalidNamespaceException
from rclpy.validate_namespace import validate_namespace

from rsw_bringup import launcher
from rsw_bringup.launcher import RunError

VALID = ["/", "/rsw", "/lab/cell_1", "/_x", "/A9", "/a__b", "/lab/cell_1/deep_er"]
INVALID = ["", "rsw", "lab/cell_1", "/rsw/", "//", "/rsw//x", "/1lab", "/lab/2cell", "/lab-1", "/a b", "/ä", "/~",
           "/{ns}", "/rsw\n"]


@pytest.mark.parametrize("ns", VALID)
def test_a_valid_namespace_is_returned_as_given(ns: str) -> None:
    assert launcher.check_namespace(ns) == ns


@pytest.mark.parametrize("ns", INVALID)
def test_an_invalid_namespace_is_refused_naming_the_flag_and_the_rule(ns: str) -> None:
    with pytest.raises(RunError) as info:
        launcher.check_namespace(ns)
    assert str(info.value) == (f"--namespace {ns!r} is not an absolute ROS namespace: '/' and then names of letters, "
                               "digits and '_' (not starting with a digit) separated by '/', e.g. /rsw or /lab/cell_1")


@pytest.mark.parametrize("ns", VALID + INVALID)
def test_check_namespace_agrees_with_rcl(ns: str) -> None:
    """What the launcher accepts the nodes' rcl must accept too, or a run fails inside every node process."""
    try:
        validate_namespace(ns)
        rcl_ok = True
    except InvalidNamespaceException:
        rcl_ok = False
    try:
        launcher.check_namespace(ns)
        ours = True
    except RunError:
        ours = False
    assert ours == rcl_ok


@pytest.mark.parametrize(("name", "logs"), [("run.mcap", "run.logs"), ("a.b.mcap", "a.b.logs"), ("run", "run.logs")])
def test_logs_sit_beside_the_mcap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, logs: str) -> None:
    monkeypatch.chdir(tmp_path)
    assert launcher.logs_dir(Path("out") / name) == tmp_path.resolve() / "out" / logs  # absolute, from a relative path


@pytest.fixture
def lock_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(launcher, "LOCK_DIR", tmp_path / "rsw-domains")
    return tmp_path / "rsw-domains"


def _hold(lock_dir: Path, dom: int) -> int:
    """Lock a domain's file as another rsw run's launcher does (flock on its own open file)."""
    lock_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock_dir / f"{dom}.lock", os.O_WRONLY | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_two_leases_at_once_get_different_ids_and_a_released_id_is_free_again(lock_dir: Path) -> None:
    with launcher.domain_lease() as a, launcher.domain_lease() as b:
        assert (a, b) == (1, 2)  # 0 is every other ROS user's default: never leased
    with launcher.domain_lease() as c:
        assert c == 1


def test_a_requested_id_is_leased_even_when_lower_ones_are_free(lock_dir: Path) -> None:
    with launcher.domain_lease(42) as dom:
        assert dom == 42
        with launcher.domain_lease() as other:
            assert other == 1


def test_a_requested_id_held_elsewhere_is_refused(lock_dir: Path) -> None:
    fd = _hold(lock_dir, 7)
    try:
        with pytest.raises(RunError) as info, launcher.domain_lease(7):
            pytest.fail("leased a domain id another run holds")
        assert str(info.value) == "no free ROS domain id among 7..7 (all in use by other rsw runs)"
        with launcher.domain_lease() as dom:
            assert dom == 1
    finally:
        os.close(fd)
    with launcher.domain_lease(7) as dom:
        assert dom == 7


def test_held_ids_are_skipped_and_none_left_is_an_error(lock_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(launcher, "DOMAINS", range(1, 4))
    fds = [_hold(lock_dir, 1), _hold(lock_dir, 3)]
    try:
        with launcher.domain_lease() as dom:
            assert dom == 2
            with pytest.raises(RunError) as info, launcher.domain_lease():
                pytest.fail("leased a fourth id out of three")
        assert str(info.value) == "no free ROS domain id among 1..3 (all in use by other rsw runs)"
    finally:
        for fd in fds:
            os.close(fd)


@pytest.mark.parametrize("discovery", ["localhost", "subnet"])
def test_ros_env_puts_the_run_on_its_domain_with_its_discovery_range(discovery: str) -> None:
    before = dict(os.environ)
    env = launcher.ros_env(17, discovery)
    assert os.environ == before  # a copy: the launcher's own environment is left alone
    assert env["ROS_DOMAIN_ID"] == "17"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == discovery.upper()
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    profile = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert profile.name == "fastdds.xml" and profile.is_file()
    assert env["RCUTILS_COLORIZED_OUTPUT"] == os.environ.get("RCUTILS_COLORIZED_OUTPUT", "0")


@pytest.mark.parametrize("discovery", ["LOCALHOST", "system_default", "off", ""])
def test_an_unknown_discovery_range_is_a_run_error(discovery: str) -> None:
    with pytest.raises(RunError) as info:
        launcher.ros_env(1, discovery)
    assert str(info.value) == f"unknown discovery range {discovery!r}; allowed: localhost, subnet"


def test_a_namespace_too_long_for_the_nodes_names_is_refused_with_the_room_left() -> None:
    """rcl refused a 246-character namespace inside every node process; the launcher says it first.
    206 characters is the most under which every node's names (the longest a parameter service of
    the controller) fit; a 206-character namespace ran here (`rsw run example1 --namespace`)."""
    assert launcher.check_namespace("/" + "a" * 205) == "/" + "a" * 205
    for n in (207, 246):
        with pytest.raises(launcher.RunError) as info:
            launcher.check_namespace("/" + "a" * (n - 1))
        assert str(info.value).startswith(f"--namespace is {n} characters long") and "at most 206" in str(info.value)
