"""The run parameters: one typed contract between the launcher that writes them and the nodes that read them.

The launcher writes a params file from a `RunParams` (`params_yaml`); every node declares the same
fields with their descriptors (`declare`) and gets a `RunParams` back. A parameter that defines the
run is read-only once declared: a peer on the domain cannot change what a node reports or does.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the launcher writes params without importing rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node

MODES = ("lockstep", "realtime")
ON_MISS = ("hold", "zero")
FILE_WRITERS = ("inline", "process")


def _meta(description: str, **extra: Any) -> dict[str, Any]:
    return {"description": description, **extra}


@dataclass(frozen=True)
class RunParams:
    """What a node of the loop needs to know about its run, beyond the scenario itself."""

    scenario_file: str = field(metadata=_meta("path of the run's resolved scenario YAML (required)"))
    output: str = field(default="", metadata=_meta("recorder: the MCAP file to write (required by the recorder)"))
    run_id: str = field(default="", metadata=_meta("the run's id, recorded in rsw_run"))
    run_index: int = field(default=0, metadata=_meta("run r uses the seed streams of simulator run r",
                                                     int_range=(0, 2**31 - 1)))
    record: bool = field(default=True, metadata=_meta("whether a recorder takes part (the start gate waits for it)"))
    mode: str = field(default="lockstep", metadata=_meta(
        "lockstep: the plant waits for u(k); realtime: the plant steps on a wall-clock timer",
        additional_constraints="one of: " + ", ".join(MODES)))
    period_ms: float = field(default=10.0, metadata=_meta("realtime: the step period in milliseconds",
                                                          float_range=(1e-3, 1e6)))
    on_miss: str = field(default="hold", metadata=_meta(
        "realtime: the plant's input when u(k) misses its tick (hold the last u, or zero)",
        additional_constraints="one of: " + ", ".join(ON_MISS)))
    foxglove_port: int = field(default=0, metadata=_meta(
        "recorder: serve the recorded topics live over the Foxglove WebSocket protocol on this port (0: off)",
        int_range=(0, 65535)))
    foxglove_host: str = field(default="127.0.0.1", metadata=_meta(
        "recorder: the address the live Foxglove server binds (127.0.0.1: this machine only)"))
    file_writer: str = field(default="inline", metadata=_meta(
        "recorder: build the MCAP records in its own process (inline) or in a writer process beside it "
        "(process: what --in-process uses, where the second core is idle)",
        additional_constraints="one of: " + ", ".join(FILE_WRITERS)))

    def check(self) -> str:
        """Why these parameters cannot define a run, or '' if they can."""
        if not self.scenario_file:
            return "parameter 'scenario_file' is required"
        if self.mode not in MODES or self.on_miss not in ON_MISS or not self.period_ms > 0:
            return (f"bad timing parameters mode={self.mode!r} (allowed {MODES}), period_ms={self.period_ms} (> 0), "
                    f"on_miss={self.on_miss!r} (allowed {ON_MISS})")
        if self.file_writer not in FILE_WRITERS:
            return f"bad parameter file_writer={self.file_writer!r} (allowed {FILE_WRITERS})"
        return ""


def _descriptor(f: dataclasses.Field[Any]) -> ParameterDescriptor:
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(description=str(f.metadata["description"]), read_only=True)
    if "additional_constraints" in f.metadata:
        d.additional_constraints = f.metadata["additional_constraints"]
    if "int_range" in f.metadata:
        lo, hi = f.metadata["int_range"]
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    if "float_range" in f.metadata:
        lo, hi = f.metadata["float_range"]
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    return d


def declare(node: Node) -> RunParams:
    """Declare every run parameter on `node` (read-only, described) and return their values."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(RunParams):
        default = f.default if f.default is not dataclasses.MISSING else ""
        node.declare_parameter(f.name, default, _descriptor(f))
        values[f.name] = node.get_parameter(f.name).value
    return RunParams(**values)


def params_yaml(p: RunParams) -> str:
    """The params file the launcher hands every node (`--ros-args --params-file`), for all node names."""
    lines = ["/**:", "  ros__parameters:"]
    for f in dataclasses.fields(RunParams):
        value = float(getattr(p, f.name)) if f.type == "float" else getattr(p, f.name)  # ROS types are strict
        lines.append(f"    {f.name}: {json.dumps(value)}")  # JSON scalars are valid YAML
    return "\n".join(lines) + "\n"
