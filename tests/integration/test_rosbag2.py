"""Recordings that rosbag2 tools read as their own, and nodes started like any ROS node.

Golden checks against rosbag2 Jazzy's conventions: a rosbag2-written bag from ros2/rosbag2
(tests/fixtures/rosbag2/only_topics.mcap, Apache-2.0) gives the metadata record's layout, the QoS
string layout, a type hash rclpy must agree with and the exact byte format of schema texts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import ROOT, rsw
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from integration.procs import free_domain
from integration.readers import read_mcap_ros2, read_rosbags
from rsw_bringup import launcher
from rsw_bringup.schemas import SEPARATOR, _msg_text, full_text, schema_text, type_hash
from rsw_core import scenario
from rsw_core.simulate import simulate

FIXTURE = ROOT / "tests" / "fixtures" / "rosbag2" / "only_topics.mcap"
INSTALL = ROOT / "ros2_ws" / "install"
NS = "/lab/cell_1"
STEPS = 200


def mcap_parts(path: Path) -> tuple[Any, list[Any], list[tuple[str, Any, Any]]]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = list(reader.iter_metadata())
        msgs = [(ch.topic, m, s) for s, ch, m in reader.iter_messages(log_time_order=False)]
    return summary, meta, msgs


def arrays(msgs: dict[str, list[dict[str, Any]]], prefix: str = "/rsw") -> dict[str, np.ndarray]:
    own = {t: sorted((m for m in v if m["frame_id"] == "rsw"), key=lambda m: m["k"]) for t, v in msgs.items()}
    return {"x": np.array([m["x"] for m in own[f"{prefix}/plant/state"]]),
            "u": np.array([m["u"] for m in own[f"{prefix}/plant/control"]])}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("rosbag2")
    out: dict[str, Any] = {"tmp": tmp}
    # A namespaced run with ROS arguments passed through (info lines suppressed by the log level).
    res = rsw("run", "example1", "--steps", str(STEPS), "--out", str(tmp / "ns.mcap"), "--json",
              "--namespace", NS, "--ros-args", "--log-level", "warn")
    assert res.returncode == 0, res.stderr
    out["ns"], out["ns_json"] = tmp / "ns.mcap", json.loads(res.stdout.strip().splitlines()[-1])
    # A default run, long enough for a best-effort rogue publisher to join mid-run.
    dom = free_domain()
    run = subprocess.Popen([str(ROOT / "scripts" / "rsw"), "run", "example3", "--steps", "8000", "--out",
                            str(tmp / "be.mcap"), "--json", "--domain-id", str(dom)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    # 6 s of rogue traffic: the recorder adds its best-effort subscription at its next 0.5 s tick,
    # and that subscription must still match the rogue (discovery can take seconds under load).
    rogue = subprocess.run([sys.executable, str(Path(__file__).with_name("rogue.py")), "--seconds", "6",
                            "--best-effort"], env=launcher.ros_env(dom), capture_output=True, text=True, timeout=90)
    stdout, stderr = run.communicate(timeout=180)
    assert run.returncode == 0, stderr
    assert "rogue sent" in rogue.stdout, rogue.stderr
    out["be"], out["be_json"] = tmp / "be.mcap", json.loads(stdout.strip().splitlines()[-1])
    return out


# ---------------------------------------------------------------- golden checks (no ROS run)


def test_schema_text_algorithm_equals_rosbag2_bytes() -> None:
    """Rebuild the fixture's texts from their own per-type parts: separators, blank lines, order."""
    summary, _, _ = mcap_parts(FIXTURE)
    texts = {s.name: s.data.decode() for s in summary.schemas.values()}
    root = texts["rcl_interfaces/msg/ParameterEvent"]
    parts = root.split("\n" + SEPARATOR + "\n")
    # Each .msg file ends in its own newline; rosbag2 adds one more "\n" before each separator.
    files = {"rcl_interfaces/msg/ParameterEvent": parts[0]}
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        files[head.removeprefix("MSG: ")] = body
    assert list(files)[1:] == ["builtin_interfaces/Time", "rcl_interfaces/Parameter", "rcl_interfaces/ParameterValue"]
    assert full_text("rcl_interfaces/msg/ParameterEvent", files.__getitem__) == root
    log = texts["rcl_interfaces/msg/Log"]
    head, sep, time_text = log.partition("\n" + SEPARATOR + "\nMSG: builtin_interfaces/Time\n")
    rebuilt = full_text("rcl_interfaces/msg/Log", {"rcl_interfaces/msg/Log": head,
                                                   "builtin_interfaces/Time": time_text}.__getitem__)
    assert sep and rebuilt == log


def test_installed_schema_texts_are_the_msg_files_plus_dependencies() -> None:
    text = schema_text("rsw_msgs/msg/PlantState")
    assert text.startswith(_msg_text("rsw_msgs/msg/PlantState") + "\n" + SEPARATOR)  # the file itself, unchanged
    assert text.count(SEPARATOR) == 2
    assert "\n\n" + SEPARATOR + "\nMSG: std_msgs/Header\n" in text
    assert text.index("MSG: std_msgs/Header") < text.index("MSG: builtin_interfaces/Time")
    # rosbags parses the format, and its RIHS01 of every recorded type is the one rosidl installed.
    from rsw_graph import topics

    for name in {**topics.RECORDED, **topics.GLOBAL_RECORDED}.values():
        store = get_typestore(Stores.ROS2_JAZZY)
        store.register(get_types_from_msg(schema_text(name), name))
        assert type_hash(name) == store.hash_rihs01(name), name
    summary, _, _ = mcap_parts(FIXTURE)
    golden = {c.topic: c.metadata["topic_type_hash"] for c in summary.channels.values()}
    assert type_hash("rcl_interfaces/msg/Log") == golden["/rosout"]


def test_inspect_on_a_foreign_mcap_lists_its_topics() -> None:
    res = rsw("inspect", str(FIXTURE))
    assert res.returncode == 0, res.stderr
    assert "not an rsw run" in res.stdout
    assert "/parameter_events" in res.stdout and "rcl_interfaces/msg/ParameterEvent" in res.stdout
    assert "Count: 7" in res.stdout
    js = json.loads(rsw("inspect", str(FIXTURE), "--json").stdout)
    assert js["rsw_run"] is False and js["messages"] == 7
    assert {t["name"]: t["count"] for t in js["topics"]} == {"/events/write_split": 0, "/parameter_events": 7,
                                                             "/rosout": 0}


def test_out_into_a_folder_that_cannot_be_created_exits_2(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    res = rsw("run", "example1", "--steps", "5", "--out", str(blocker / "sub" / "run.mcap"))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "--out folder" in res.stderr and "cannot be created" in res.stderr
    res = rsw("run", "example1", "--steps", "5", "--namespace", "rel/ative", "--out", str(tmp_path / "x.mcap"))
    assert res.returncode == 2 and "--namespace" in res.stderr and not (tmp_path / "x.mcap").exists()


def test_console_scripts_fail_cleanly_on_a_missing_scenario(tmp_path: Path) -> None:
    for pkg, exe in (("rsw_plant", "plant"), ("rsw_attacker", "attacker"), ("rsw_controller", "controller"),
                     ("rsw_bringup", "recorder")):
        script = INSTALL / pkg / "lib" / pkg / exe
        assert script.is_file(), script
        with launcher.domain_lease() as dom:
            env = launcher.ros_env(dom)
            env["ROS_LOG_DIR"] = str(tmp_path / "ros-log")
            res = subprocess.run([str(script), "--ros-args", "-p", f"scenario_file:={tmp_path / 'missing.yaml'}",
                                  "-p", f"output:={tmp_path / 'o.mcap'}"], env=env, capture_output=True,
                                 text=True, timeout=60)
        assert res.returncode == 2, (exe, res.stderr)
        assert "scenario_file" in res.stderr and "Traceback" not in res.stderr, res.stderr


# ---------------------------------------------------------------- recorded runs


def test_rosbag2_metadata_record_at_open_and_close(runs: dict[str, Any]) -> None:
    _, fixture_meta, _ = mcap_parts(FIXTURE)
    golden = yaml.safe_load(fixture_meta[-1].metadata["serialized_metadata"])
    summary, meta, _ = mcap_parts(runs["ns"])
    records = [m for m in meta if m.name == "rosbag2"]
    assert len(records) == 2 and {m.name for m in meta} == {"rosbag2", "rsw_run", "rsw_result"}
    opened, closed = (yaml.safe_load(m.metadata["serialized_metadata"]) for m in records)
    for bag in (opened, closed):
        assert list(bag) == list(golden), "the keys and their order of rosbag2_storage/yaml.hpp"
        assert bag["version"] == 9 and bag["storage_identifier"] == "mcap" and bag["ros_distro"] == "jazzy"
        assert bag["relative_file_paths"] == ["ns.mcap"] and bag["files"][0]["path"] == "ns.mcap"
    assert opened["message_count"] == 0 and opened["topics_with_message_count"] == []
    assert opened["custom_data"]["rsw_run.run_id"] == json.dumps(runs["ns_json"]["run_id"])
    counts = summary.statistics.channel_message_counts
    per_topic = {t["topic_metadata"]["name"]: t["message_count"] for t in closed["topics_with_message_count"]}
    assert per_topic == {ch.topic: counts.get(cid, 0) for cid, ch in summary.channels.items()}
    assert closed["message_count"] == summary.statistics.message_count == sum(per_topic.values())
    assert closed["starting_time"]["nanoseconds_since_epoch"] == summary.statistics.message_start_time
    assert closed["duration"]["nanoseconds"] == (summary.statistics.message_end_time
                                                 - summary.statistics.message_start_time)
    assert closed["custom_data"]["rsw_result.complete"] == "true"
    for entry in closed["topics_with_message_count"]:
        md = entry["topic_metadata"]
        assert list(md) == list(golden["topics_with_message_count"][0]["topic_metadata"])
        assert md["serialization_format"] == "cdr" and md["type_description_hash"].startswith("RIHS01_")
        assert isinstance(md["offered_qos_profiles"], list)  # version 9: a YAML list, not a string


def test_channels_carry_type_hash_and_jazzy_qos_of_real_publishers(runs: dict[str, Any]) -> None:
    fixture, _, _ = mcap_parts(FIXTURE)
    golden_rosout = next(c for c in fixture.channels.values() if c.topic == "/rosout")
    golden_keys = [line.split(":")[0] for line in golden_rosout.metadata["offered_qos_profiles"].splitlines()]
    summary, _, _ = mcap_parts(runs["ns"])
    chans = {c.topic: c for c in summary.channels.values()}
    # rclpy's hash of rcl_interfaces/msg/Log is the one rosbag2 wrote into the fixture.
    assert chans["/rosout"].metadata["topic_type_hash"] == golden_rosout.metadata["topic_type_hash"]
    store = get_typestore(Stores.ROS2_JAZZY)
    for topic in (f"{NS}/plant/state", f"{NS}/plant/control", f"{NS}/attacker/events", f"{NS}/monitor/status"):
        ch = chans[topic]
        name = summary.schemas[ch.schema_id].name
        store.register(get_types_from_msg(summary.schemas[ch.schema_id].data.decode(), name))
        assert ch.metadata["topic_type_hash"] == store.hash_rihs01(name), "rclpy's RIHS01 = rosbags' from the text"
        text = ch.metadata["offered_qos_profiles"]
        assert [line.split(":")[0] for line in text.splitlines()] == golden_keys, "rosbag2's layout"
        (qos,) = parse_qos(text)  # exactly one publisher offers each loop topic
        assert qos.reliability.name == "RELIABLE" and qos.durability.name == "VOLATILE"
        assert "reliability: reliable" in text and "liveliness: automatic" in text
    rosout = parse_qos(chans["/rosout"].metadata["offered_qos_profiles"])
    assert len(rosout) == 4 and all(q.durability.name == "TRANSIENT_LOCAL" for q in rosout)  # one per node


def test_clock_and_log_times_are_simulated_time(runs: dict[str, Any]) -> None:
    summary, _, msgs = mcap_parts(runs["ns"])
    dt = int(scenario.load("example1").sample_time * 1e9)
    clock = sorted(m.log_time for t, m, _ in msgs if t == "/clock")
    assert clock == [k * dt for k in range(STEPS + 1)]
    with open(runs["ns"], "rb") as f:
        for _s, ch, m, dec in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                log_time_order=False):
            if ch.topic == "/clock":
                assert m.log_time == dec.clock.sec * 10**9 + dec.clock.nanosec
            elif ch.topic.startswith(NS):
                assert m.log_time == dec.header.stamp.sec * 10**9 + dec.header.stamp.nanosec == dec.k * dt
                assert m.publish_time == m.log_time  # the source's own stamp
    assert summary.statistics.message_end_time <= STEPS * dt, "a 200 s simulated run plays back in 200 s"


def test_namespaced_run_equals_the_simulator_with_both_readers(runs: dict[str, Any]) -> None:
    ref = simulate(scenario.load("example1").with_overrides(steps=STEPS), runs=1)
    with AnyReader([runs["ns"]]) as reader:
        topics_in_file = {c.topic for c in reader.connections}
    assert {f"{NS}/plant/state", f"{NS}/controller/measurement", f"{NS}/plant/control"} <= topics_in_file
    assert not any(t.startswith("/rsw/") for t in topics_in_file)
    for got in (_read_ns_mcap(runs["ns"]), _read_ns_rosbags(runs["ns"])):
        g = arrays(got, prefix=NS)
        assert np.array_equal(g["x"], ref.x[0]) and np.array_equal(g["u"], ref.u[0])
    js = runs["ns_json"]
    assert js["complete"] and js["steps"] == STEPS and js["namespace"] == NS
    logs = Path(js["logs"])
    assert logs == runs["ns"].with_name("ns.logs") and (logs / "plant.log").is_file()
    assert (logs / "recorder.log").is_file() and (logs / "ros-log").is_dir()
    # --ros-args --log-level warn reached every node: none of their info lines is on /rosout.
    with open(runs["ns"], "rb") as f:
        lines = [d for _s, ch, _m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                 if ch.topic == "/rosout"]
    assert all(line.level >= 30 for line in lines)


def _read_ns_mcap(path: Path) -> dict[str, list[dict[str, Any]]]:
    return _renamed(path, lambda p: read_mcap_ros2(p)[0])


def _read_ns_rosbags(path: Path) -> dict[str, list[dict[str, Any]]]:
    return _renamed(path, read_rosbags)


def _renamed(path: Path, read: Any) -> dict[str, list[dict[str, Any]]]:
    """The test readers know the default names; read the namespaced topics under theirs."""
    from integration import readers

    saved = dict(readers.FIELDS)
    readers.FIELDS.clear()
    readers.FIELDS.update({t.replace("/rsw", NS, 1): f for t, f in saved.items()})
    try:
        return read(path)
    finally:
        readers.FIELDS.clear()
        readers.FIELDS.update(saved)


def test_best_effort_rogue_is_recorded_without_duplicating_the_loop(runs: dict[str, Any]) -> None:
    msgs, _, summary = read_mcap_ros2(runs["be"])
    meas = msgs["/rsw/controller/measurement"]
    rogue = [m for m in meas if m["frame_id"] != "rsw"]
    own = [m["k"] for m in meas if m["frame_id"] == "rsw"]
    assert len(rogue) >= 5, "the best-effort publisher's messages are in the file"
    assert sorted(own) == list(range(8000)), "each of the loop's messages exactly once"
    ctl_own = sorted(m["k"] for m in msgs["/rsw/plant/control"] if m["frame_id"] == "rsw")
    assert ctl_own == list(range(8000))
    ref = simulate(scenario.load("example3").with_overrides(steps=8000), runs=1)
    g = arrays(msgs)
    assert np.array_equal(g["x"], ref.x[0]) and np.array_equal(g["u"], ref.u[0])
    js = runs["be_json"]
    counted = js["foreign_messages"]["/rsw/controller/measurement"]
    assert js["complete"] and counted >= len(rogue)
    if counted > len(rogue):  # the rest went beyond the recorder's per-topic cap: counted, not written
        from rsw_bringup.recorder import FOREIGN_BYTES_CAP

        with open(runs["be"], "rb") as f:
            found = make_reader(f).iter_messages(topics=["/rsw/controller/measurement"])
            written = sum(len(m.data) for _s, ch, m in found if ch.metadata.get("rsw_origin") == "foreign")
        assert FOREIGN_BYTES_CAP - 4096 < written <= FOREIGN_BYTES_CAP, (written, counted, len(rogue))
    # The loop's reliable readers never matched it: nothing was rejected, so no diagnostics.
    assert js["topics"]["/rsw/diagnostics"] == 0
    chans = {c.topic: c for c in summary.channels.values()}
    assert "offered_qos_profiles" in chans["/rsw/controller/measurement"].metadata


def test_console_scripts_run_the_loop_like_ros2_run(tmp_path: Path) -> None:
    """Start the four installed executables by hand, as `ros2 run PKG EXE --ros-args ...` would."""
    out = tmp_path / "scripts.mcap"
    params = tmp_path / "params.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    scenario_file: 'example1'\n    output: '{out}'\n"
                      "    run_id: 'byhand'\n")
    procs = {}
    with launcher.domain_lease() as dom:
        env = launcher.ros_env(dom)
        env["ROS_LOG_DIR"] = str(tmp_path / "ros-log")
        for pkg, exe in (("rsw_bringup", "recorder"), ("rsw_plant", "plant"), ("rsw_attacker", "attacker"),
                         ("rsw_controller", "controller")):
            procs[exe] = subprocess.Popen([str(INSTALL / pkg / "lib" / pkg / exe), "--ros-args", "--params-file",
                                           str(params)], env=env, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True)
        try:
            assert procs["recorder"].wait(timeout=120) == 0, procs["recorder"].stdout.read()  # type: ignore[union-attr]
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.send_signal(2)
            deadline = time.monotonic() + 20
            for p in procs.values():
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    ref = simulate(scenario.load("example1"), runs=1)
    g = arrays(read_rosbags(out))
    assert np.array_equal(g["x"], ref.x[0]) and np.array_equal(g["u"], ref.u[0])


def test_foxglove_layout_names_recorded_topics_and_fields() -> None:
    import importlib
    import re

    from rsw_graph import topics

    layout = json.loads((ROOT / "docs" / "foxglove" / "rsw-run.json").read_text())
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in layout["configById"].values() if "topicPath" in c]
    assert len(paths) >= 15
    recorded = {**topics.RECORDED, **topics.GLOBAL_RECORDED}
    for path in paths:
        topic, _, field = path.partition(".")
        assert topic in recorded, path
        if field:
            pkg, _, name = recorded[topic].split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
            assert re.sub(r"\[\d+\]$", "", field) in cls.get_fields_and_field_types(), path
    panels = set(layout["configById"])
    assert set(re.findall(r'"([A-Za-z]+![a-z]+)"', json.dumps(layout["layout"]))) == panels
