"""Issue 12, seeing a run: `rsw report` in a real headless Chromium, `rsw run --foxglove` with a real client.

The report (Debian's Chromium, driven by playwright) renders its charts offline, shows the very
numbers `rsw inspect --json` prints, logs no console error, and its screenshot is not blank; the
same for a Monte Carlo folder of `rsw run --runs`. The live view: a `websockets` client subscribes
to every channel the foxglove-sdk server advertises, decodes the plant's state with the advertised
ros2msg schema (mcap_ros2, not our code) while the run goes on, leaves abruptly, and a second
client joins late; the run still completes, and its file holds the same messages as run 0 of the
study (the same seed and steps, recorded without --foxglove). A port in use is refused before
anything starts. One small study serves every test here: graph runs are the cost.
"""


from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import shutil
import socket
import struct
import subprocess
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROOT, RSW
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic

from integration.readers import raw_by_topic

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
STEPS = "1500"  # long enough to watch live; run 0 of the study is the same run without --foxglove
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run"]

if not Path(CHROMIUM).exists():  # CI installs it (.ci/run); elsewhere say how
    if os.environ.get("CI"):
        raise RuntimeError("chromium is missing: .ci/run installs Debian's chromium before `make test`")
    pytest.skip("Debian's chromium is not installed (apt-get install chromium)", allow_module_level=True)


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small Monte Carlo through the graph; its run 0 is the single run the run report shows."""
    out = tmp_path_factory.mktemp("report") / "mc"
    res = _rsw("run", "example3", "--runs", "3", "--parallel", "3", "--steps", STEPS, "--out", str(out), timeout=600)
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield ctx
        ctx.close()


def _rsw(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(RSW), *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _cli(*args: str) -> tuple[int, str, str]:
    """The command line in this process (the graph runs above go through scripts/rsw)."""
    from rsw_cli.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def _open(ctx: Any, page_path: Path, shot: Path) -> tuple[Any, list[str], list[str]]:
    """Load the page from disk; console errors and every URL it asked for."""
    page = ctx.new_page()
    errors: list[str] = []
    urls: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: urls.append(r.url))
    page.goto(page_path.as_uri())
    page.wait_for_selector("body[data-charts]", timeout=60_000)
    page.screenshot(path=str(shot), full_page=True)
    return page, errors, urls


def _not_blank(png: Path) -> None:
    from PIL import Image

    img = np.asarray(Image.open(png).convert("L"), dtype=float)
    assert img.shape[0] > 400 and img.std() > 10, f"{png}: looks blank (std {img.std():.1f})"
    assert (img < 128).mean() > 0.01  # ink: lines, text, axes


def _cells(page: Any, selector: str) -> dict[str, Any]:
    return {e.get_attribute("data-key"): json.loads(e.inner_text()) for e in page.query_selector_all(selector)}


def test_run_report_shows_inspect_numbers(study: Path, browser: Any, tmp_path: Path) -> None:
    mcap = study / "run-0000.mcap"
    out = tmp_path / "run.html"
    code, _, err = _cli("report", str(mcap), "--out", str(out))
    assert code == 0, err
    want = json.loads(_cli("inspect", str(mcap), "--json")[1])
    page, errors, urls = _open(browser, out, tmp_path / "run.png")
    assert errors == []
    assert urls == [out.as_uri()]  # nothing fetched: scripts and data are inline
    assert page.get_attribute("body", "data-charts") == "6"  # x/x̄, ||x||, σ/σ̄, attacks, 2 monitor
    assert page.locator(".chart canvas").count() == 6
    shown = _cells(page, "table.summary td[data-key]")
    scalars = {k: v for k, v in want.items() if not isinstance(v, dict | list)}
    assert shown == scalars
    assert _cells(page, "table.topics td[data-key]") == want["topics"]
    assert want["complete"] is True and want["steps"] == int(STEPS)
    for line in _cli("inspect", str(mcap))[1].splitlines()[1:]:  # the text summary, verbatim
        assert line.strip() in page.inner_text("#inspect-text")
    assert "name: example3" in page.text_content("#scenario")  # inside a closed <details>
    _not_blank(tmp_path / "run.png")


def test_run_report_shows_the_hosted_detector(browser: Any, tmp_path: Path) -> None:
    """Issue 19: a noisy run with a chi-square hosted in the controller; the report adds its chart
    (statistic against threshold, alarms marked) and the numbers `rsw inspect --json` gives for it."""
    import yaml

    data = yaml.safe_load((ROOT / "ros2_ws/src/rsw_core/rsw_core/builtin/example3-noisy.yaml").read_text())
    data["steps"] = 200
    data["detector"] = {"kind": "chi2", "threshold": 9.21}  # P(chi2_2 > 9.21) = 0.01 per step
    sc = tmp_path / "noisy.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    mcap = tmp_path / "noisy.mcap"
    res = _rsw("run", str(sc), "--out", str(mcap))
    assert res.returncode == 0, res.stderr
    want = json.loads(_cli("inspect", str(mcap), "--json")[1])["detector"]
    assert want["kind"] == "chi2" and want["alarms"] > 0  # the Bernoulli deception is seen
    out = tmp_path / "noisy.html"
    code, _, err = _cli("report", str(mcap), "--out", str(out))
    assert code == 0, err
    page, errors, _ = _open(browser, out, tmp_path / "noisy.png")
    assert errors == []
    assert page.get_attribute("body", "data-charts") == "7"  # the run's six and the detector's
    assert f"alarms ({want['alarms']})" in page.inner_text("body")
    assert _cells(page, "table.detector td[data-key]") == want
    _not_blank(tmp_path / "noisy.png")


def test_montecarlo_report_shows_the_per_run_table(study: Path, browser: Any, tmp_path: Path) -> None:
    out = tmp_path / "mc.html"
    code, _, err = _cli("report", str(study), "--out", str(out))
    assert code == 0, err
    agg = json.loads((study / "aggregate.json").read_text())
    page, errors, urls = _open(browser, out, tmp_path / "mc.png")
    assert errors == [] and urls == [out.as_uri()]
    assert page.get_attribute("body", "data-charts") == "2"
    head = _cells(page, "table.summary td[data-key]")
    assert head["psi"] == agg["psi"] and head["runs_complete"] == 3 and head["ms_x_final"] == agg["ms_x"][-1]
    assert head["ms_xtilde_final"] == agg["ms_xtilde"][-1] and head["chi_final"] == agg["chi"][-1]
    rows = page.query_selector_all("table.per-run tr[data-run]")
    assert len(rows) == 3
    for row, want in zip(rows, agg["per_run"], strict=True):
        got = {c.get_attribute("data-field"): json.loads(c.inner_text()) for c in row.query_selector_all("td")}
        assert got["final_norm"] == want["final_norm"] and got["tail_ms"] == want["tail_ms"]
        assert got["equals_simulator"] is True and got["run_index"] == want["run_index"]
    legend = page.inner_text("#chart-ms")
    assert "ψ = " in legend and "E||x̃(k)||²" in legend and "max over runs" in legend
    _not_blank(tmp_path / "mc.png")


def test_report_bad_input_is_a_usage_error(tmp_path: Path) -> None:
    code, _, err = _cli("report", str(tmp_path), "--out", str(tmp_path / "r.html"))
    assert code == 2 and err.startswith("rsw report: error: ") and "without aggregate.json" in err
    code, _, err = _cli("report", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "r.txt"))
    assert code == 2 and "--out: must name an .html file" in err
    (tmp_path / "x.mcap").write_text("not mcap")
    code, _, err = _cli("report", str(tmp_path / "x.mcap"), "--out", str(tmp_path / "r.html"))
    assert code == 2 and "not an MCAP file" in err
    assert not (tmp_path / "r.html").exists()


# ---------------------------------------------------------------- live view


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _watch(port: int, proc: subprocess.Popen[str], want_states: int, abrupt: bool = False) -> dict[str, Any]:
    """Connect (retrying until the recorder's server is up), subscribe to everything, decode states."""
    from websockets.asyncio.client import connect

    deadline = time.monotonic() + 120
    while True:
        assert proc.poll() is None, "the run ended before its live view could be reached"
        try:
            ws = await connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=5)  # type: ignore[arg-type]
            break
        except OSError:
            assert time.monotonic() < deadline, "no live view within 120 s"
            await asyncio.sleep(0.2)
    channels: dict[int, dict[str, Any]] = {}
    subs: dict[int, int] = {}
    states: list[tuple[Any, bool, bytes]] = []
    counts: dict[str, int] = {}
    decoders: dict[str, Any] = {}
    try:
        while len(states) < want_states:
            raw = await asyncio.wait_for(ws.recv(), timeout=120)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        sid = len(subs) + 1
                        subs[sid] = ch["id"]
                        new.append({"id": sid, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            assert raw[0] == 0x01  # MessageData: opcode, subscription id, log time, payload
            sid, _log_time = struct.unpack_from("<IQ", raw, 1)
            ch = channels[subs[sid]]
            counts[ch["topic"]] = counts.get(ch["topic"], 0) + 1
            if ch["topic"] == "/rsw/plant/state":
                dec = decoders.setdefault(ch["schemaName"], generate_dynamic(ch["schemaName"], ch["schema"])
                                          [ch["schemaName"]])
                payload = bytes(raw[13:])
                states.append((dec(payload), proc.poll() is None, payload))
    finally:
        if abrupt:
            ws.transport.abort()  # leaves mid-run without a word
        else:
            await ws.close()
    return {"channels": list(channels.values()), "states": states, "counts": counts}


async def _two_clients(port: int, proc: subprocess.Popen[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """One client drops its connection (no close handshake) after 50 states; another joins then."""
    first = await _watch(port, proc, 50, abrupt=True)
    return first, await _watch(port, proc, 5)


def _in_thread(coro: Any) -> Any:
    """asyncio.run in a thread of its own (playwright's sync API holds this thread's event loop)."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


def test_live_run_is_watched_and_recorded_the_same(study: Path, tmp_path: Path) -> None:
    port = _free_port()
    live, plain = tmp_path / "live.mcap", study / "run-0000.mcap"
    proc = subprocess.Popen([str(RSW), "run", "example3", "--steps", STEPS, "--foxglove", "--foxglove-port",
                             str(port), "--out", str(live)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        first, late = _in_thread(_two_clients(port, proc))
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert f"ws://127.0.0.1:{port}" in out
    with open(live, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    recorded = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    advertised = {c["topic"]: c for c in first["channels"]}
    assert set(advertised) == set(recorded)  # every recorded topic, no other
    for topic, ch in advertised.items():
        assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg"
        assert ch["schemaName"] == recorded[topic].name and ch["schema"] == recorded[topic].data.decode()
    in_file = {data for _, data in raw_by_topic(live)["/rsw/plant/state"]}
    for watch in (first, late):
        assert all(during for _, during, _ in watch["states"])  # decoded while the run went on
        assert all(payload in in_file for _, _, payload in watch["states"])  # the very bytes recorded
        ks = [int(m.k) for m, _, _ in watch["states"]]
        assert ks == sorted(ks) and len(set(ks)) == len(ks)
        assert all(len(m.x) == 2 and m.header.frame_id == "rsw" for m, _, _ in watch["states"])
        assert {"/rsw/controller/measurement", "/rsw/plant/control", "/rsw/attacker/events"} <= set(watch["counts"])
    assert min(int(m.k) for m, _, _ in late["states"]) > max(int(m.k) for m, _, _ in first["states"])
    # the same run without --foxglove wrote the same messages (rosout holds wall-clock log lines)
    a, b = raw_by_topic(live), raw_by_topic(plain)
    assert set(a) == set(b)
    for topic in a:
        if topic != "/rosout":
            assert a[topic] == b[topic], topic
    assert len(a["/rsw/plant/state"]) == int(STEPS) + 1


def test_port_in_use_is_refused_before_anything_starts(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = tmp_path / "r.mcap"
        code, _, err = _cli("run", "example1", "--foxglove", "--foxglove-port", str(port), "--out", str(out))
    assert code == 2, err
    assert f"rsw run: error: --foxglove-port: 127.0.0.1:{port} is already in use" in err
    assert not out.exists() and not (tmp_path / "r.logs").exists()
    code, _, err = _cli("run", "example1", "--foxglove-port", "9000", "--runs", "2", "--foxglove", "--out", str(out))
    assert code == 2 and "--foxglove-port" not in err and "--foxglove: serves one run live" in err
    code, _, err = _cli("run", "example1", "--foxglove-port", "9000", "--out", str(out))
    assert code == 2 and "--foxglove-port: applies only with --foxglove" in err
