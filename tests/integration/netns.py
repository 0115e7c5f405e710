"""Test hosts on one machine: network namespaces joined by veth pairs to a bridge in its own namespace.

Every namespace, link and address is made by the caller's test and removed afterwards; the subnet
is one the test picks (10.231.N.0/24), so parallel sets of hosts never clash.
"""

from __future__ import annotations

import subprocess
import uuid
from collections.abc import Iterator
from contextlib import contextmanager


class Forbidden(RuntimeError):
    """This machine does not let the test make network namespaces."""


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@contextmanager
def hosts(roles: list[str], subnet: int) -> Iterator[dict[str, tuple[str, str]]]:
    """{role: (namespace, address)} for each role, address 10.231.<subnet>.<i>, i from 1 in order."""
    tag = uuid.uuid4().hex[:5]
    bridge_ns = f"rswbr{tag}"
    try:
        ip("netns", "add", bridge_ns)
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        raise Forbidden(f"ip netns add failed: {exc}") from None
    made = [bridge_ns]
    out: dict[str, tuple[str, str]] = {}
    try:
        try:
            _build(bridge_ns, tag, roles, subnet, made, out)
        except subprocess.CalledProcessError as exc:  # no bridge or veth support here: no hosts either
            raise Forbidden(f"{' '.join(exc.cmd)} failed: {exc.stderr.strip()}") from None
        yield out
    finally:
        for ns in reversed(made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _build(bridge_ns: str, tag: str, roles: list[str], subnet: int, made: list[str],
           out: dict[str, tuple[str, str]]) -> None:
    """The bridge, and per role a namespace with a veth pair on it, an address and multicast route."""
    ip("-n", bridge_ns, "link", "add", "br0", "type", "bridge")
    ip("-n", bridge_ns, "link", "set", "br0", "up")
    for i, role in enumerate(roles, start=1):
        ns, addr = f"rswh{i}{tag}", f"10.231.{subnet}.{i}"
        ip("netns", "add", ns)
        made.append(ns)
        ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}", "netns", bridge_ns)
        ip("-n", bridge_ns, "link", "set", f"p{i}", "master", "br0")
        ip("-n", bridge_ns, "link", "set", f"p{i}", "up")
        ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
        ip("-n", ns, "link", "set", "eth0", "up")
        ip("-n", ns, "link", "set", "lo", "up")
        ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")  # DDS discovery multicast
        out[role] = (ns, addr)
