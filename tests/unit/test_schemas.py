"""The .msg files are the one list of recorded fields: the reader, the core's monitor and the nodes follow them."""

from __future__ import annotations

import dataclasses

import pytest

from rsw_bringup import schemas
from rsw_core import monitor
from rsw_graph import topics


def test_plant_state_fields_in_cdr_order() -> None:
    assert schemas.fields("rsw_msgs/msg/PlantState") == (("k", "u64"), ("x", "f64[]"), ("mode", "u8"),
                                                          ("strategy", "u8"))


def test_monitor_status_matches_the_core_dataclass() -> None:
    """A field added to MonitorStatus.msg without the core's MonitorStatus (or back) fails here, not in a run."""
    msg = [name for name, _ in schemas.fields("rsw_msgs/msg/MonitorStatus")]
    assert msg[0] == "k"
    assert msg[1:] == [f.name for f in dataclasses.fields(monitor.MonitorStatus)]


def test_every_recorded_rsw_type_is_decodable() -> None:
    from rsw_analysis.inspect_run import FIELDS

    rsw_types = {t for t in topics.RECORDED.values() if t.startswith("rsw_msgs/")}
    assert set(FIELDS) == rsw_types
    assert all(FIELDS[t] and FIELDS[t][0] == ("k", "u64") for t in rsw_types)


def test_schema_text_has_dependencies() -> None:
    text = schemas.schema_text("rsw_msgs/msg/PlantState")
    assert text.startswith("# ") or "uint64 k" in text
    assert f"{schemas.SEPARATOR}\nMSG: std_msgs/Header\n" in text


def test_undecodable_field_type_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    schemas.fields.cache_clear()
    monkeypatch.setattr(schemas, "_msg_text", lambda type_name: "std_msgs/Header header\nstring note\n")
    with pytest.raises(ValueError, match="field note has type string"):
        schemas.fields("rsw_msgs/msg/Fake")
    schemas.fields.cache_clear()
