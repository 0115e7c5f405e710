"""rsw_analysis.cluster.parse: what a --cluster value names (no cluster is started here)."""

from __future__ import annotations

import pytest

from rsw_analysis import cluster


@pytest.mark.parametrize(("spec", "parsed"), [
    ("local", ("local", 2)),
    ("local:1", ("local", 1)),
    ("local:16", ("local", 16)),
    ("sched:8786", ("address", "tcp://sched:8786")),  # a bare HOST:PORT is a TCP address
    ("10.0.0.5:8786", ("address", "tcp://10.0.0.5:8786")),
    ("localhost:8786", ("address", "tcp://localhost:8786")),  # 'local' only as a whole word before ':'
    ("tcp://sched:8786", ("address", "tcp://sched:8786")),
    ("tls://sched:8786", ("address", "tls://sched:8786")),  # another scheme is kept as given
])
def test_a_value_names_a_local_cluster_or_a_scheduler(spec: str, parsed: tuple[str, int | str]) -> None:
    assert cluster.parse(spec) == parsed


@pytest.mark.parametrize("spec", ["local:0", "local:-1", "local:x", "local:1.5", "local:2:3", "local:", "local:²"])
def test_local_needs_a_whole_number_of_workers(spec: str) -> None:
    with pytest.raises(cluster.ClusterError) as info:
        cluster.parse(spec)
    assert str(info.value) == f"--cluster: 'local:N' needs a whole number N >= 1, got {spec!r}"


@pytest.mark.parametrize("spec", ["sched", "localhost", ""])
def test_a_name_without_a_port_is_refused_naming_the_flag(spec: str) -> None:
    """A host name alone is more likely a typo than a scheduler on Dask's default port."""
    with pytest.raises(cluster.ClusterError) as info:
        cluster.parse(spec)
    assert str(info.value) == ("--cluster: expected local, local:N or a scheduler address such as tcp://HOST:8786, "
                               f"got {spec!r}")


def test_cluster_error_is_a_usage_error() -> None:
    """The command line maps it to exit 2 with its message, never a traceback."""
    from rsw_cli.errors import usage_errors

    assert issubclass(cluster.ClusterError, usage_errors())


@pytest.mark.parametrize("spec", ["host:", "tcp://host", "tcp://host:", "host:port"])
def test_an_address_without_a_numeric_port_is_refused(spec: str) -> None:
    with pytest.raises(cluster.ClusterError, match="needs a port, such as tcp://HOST:8786"):
        cluster.parse(spec)
