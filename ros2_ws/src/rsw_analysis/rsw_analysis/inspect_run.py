"""Look at a recorded run: fast columnar read of an rsw MCAP file and a one-screen summary.

Reading goes chunk by chunk (mcap's StreamReader with emit_chunks=True, then our own walk over
the decompressed chunk records) and decodes the CDR payloads of each topic in bulk with numpy:
messages of one topic and one byte length share one layout, which is found from the first of
them and checked against rclpy's deserializer. This keeps a 100,000-step file well under a
second where rclpy's per-message deserialize_message takes about 20 s.

A file without its summary/footer (writer killed) is read up to its last complete chunk and
reported as truncated; it never raises past `inspect` except for input that is not an MCAP
file at all (InspectError).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from rsw_analysis.summary import AlarmEvent, DetectorSummary, MonitorSummary, RunSummary, TimingSummary
from rsw_bringup import runinfo, schemas
from rsw_bringup.runinfo import ForeignPublisher
from rsw_core.monitor import ALARM_NAMES
from rsw_graph import topics

MAGIC = b"\x89MCAP0\r\n"
DEFAULT_NAMESPACE = topics.NAMESPACE
# header.frame_id of the loop's own messages; other publishers' traffic is recorded but not analysed.
FRAME_ID: str = getattr(topics, "FRAME_ID", "rsw")

# The recorded message types (all but diagnostics), field by field in CDR order after std_msgs/Header,
# read from their .msg files (rsw_bringup.schemas.fields): the .msg is the one list of fields.
FIELDS: dict[str, list[tuple[str, str]]] = {
    t: list(schemas.fields(t)) for t in sorted(set(topics.RECORDED.values())) if t.startswith("rsw_msgs/")}
_MSG_HEAD = struct.Struct("<BQH")  # opcode, record length, channel id of a Message record
_MSG_DATA_OFFSET = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log_time, publish_time


class InspectError(ValueError):
    """The input cannot be read as an rsw MCAP file at all (missing, not MCAP, ...)."""


@dataclass
class RunData:
    """What a recorded file holds, as columns: topics[topic][field] -> array sorted by k."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    foreign: dict[str, int] = field(default_factory=dict)  # messages not from the loop's nodes
    truncated: bool = False
    stop_reason: str = ""
    namespace: str = DEFAULT_NAMESPACE  # the run's namespace: its loop topics are NS/plant/state, ...

    def name(self, topic: str) -> str:
        """A loop topic's name in this file ('/rsw/plant/state' under the default namespace)."""
        return topic if self.namespace == DEFAULT_NAMESPACE else topics.in_namespace(topic, self.namespace)

    @property
    def info(self) -> dict[str, str]:
        """The raw `rsw_run` record (strings)."""
        return self.metadata.get(runinfo.RUN_RECORD, {})

    @property
    def result(self) -> dict[str, str]:
        """The raw `rsw_result` record (strings)."""
        return self.metadata.get(runinfo.RESULT_RECORD, {})

    @property
    def run_info(self) -> runinfo.RunInfo:
        return runinfo.decode_run(self.info)

    @property
    def run_result(self) -> runinfo.RunResult:
        return runinfo.decode_result(self.result)

    def meta(self, key: str, default: Any = None) -> Any:
        return self.run_info.get(key, default)

    def scenario_dict(self) -> dict[str, Any]:
        try:
            data = yaml.safe_load(self.info.get("scenario", "")) or {}
        except yaml.YAMLError:
            return {}
        return data if isinstance(data, dict) else {}

    def column(self, topic: str, name: str) -> np.ndarray:
        return self.topics.get(topic, {}).get(name, np.empty(0))

    def states(self) -> np.ndarray:
        """x(k) for the recorded k, shape (n, n_x)."""
        x = self.column(topics.STATE, "x")
        return x if x.ndim == 2 else x.reshape(0, 0)


# ---------------------------------------------------------------- reading


def _check_mcap(p: Path) -> None:
    if not p.exists():
        raise InspectError(f"'{p}' does not exist")
    if not p.is_file():
        raise InspectError(f"'{p}' is not a file")
    try:
        with open(p, "rb") as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise InspectError(f"cannot read '{p}': {exc.strerror}") from None
    if head != MAGIC:
        raise InspectError(f"'{p}' is not an MCAP file (no MCAP magic at its start)")


def _chunk_messages(chunk: Chunk, out: dict[int, list[bytes]], run: RunData) -> None:
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise McapError(f"unsupported chunk compression {chunk.compression!r}")
    pos, end, head = 0, len(data), _MSG_HEAD.unpack_from
    while pos < end:
        op, length, cid = head(data, pos)
        if op == 0x05:
            lst = out.get(cid)
            if lst is None:
                lst = out[cid] = []
            lst.append(data[pos + _MSG_DATA_OFFSET:pos + 9 + length])
        elif op in (0x03, 0x04):  # schema / channel inside the chunk: let mcap parse it
            rec_stream = ReadDataStream(BytesIO(data[pos + 9:pos + 9 + length]))
            if op == 0x03:
                s = Schema.read(rec_stream)
                run.schemas[s.id] = s
            else:
                c = Channel.read(rec_stream)
                run.channels[c.id] = c
        pos += 9 + length


def read_columns(path: str | Path) -> RunData:
    """Read every record of the file that made it to disk; decode the rsw topics into columns."""
    p = Path(path)
    _check_mcap(p)
    run = RunData(path=p)
    raw: dict[int, list[bytes]] = {}
    footer = False
    try:
        with open(p, "rb") as f:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    _chunk_messages(rec, raw, run)
                elif isinstance(rec, Message):
                    raw.setdefault(rec.channel_id, []).append(rec.data)
                elif isinstance(rec, Schema):
                    run.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    run.channels[rec.id] = rec
                elif isinstance(rec, Metadata):
                    run.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Header):
                    run.header = rec
                elif isinstance(rec, Footer):
                    footer = True
    except Exception as exc:  # EndOfFile at the cut, or a decompressor/struct error in a torn chunk
        run.stop_reason = f"{type(exc).__name__}: {exc}"
        footer = False
    run.truncated = not footer
    for cid, msgs in raw.items():
        ch = run.channels.get(cid)
        if ch is None:
            continue
        if ch.metadata.get("rsw_origin") == "foreign":  # not the run's own (rsw_graph.origin): counted only
            run.foreign[ch.topic] = run.foreign.get(ch.topic, 0) + len(msgs)
            continue
        schema = run.schemas.get(ch.schema_id)
        type_name = schema.name if schema is not None else topics.RECORDED.get(ch.topic, "")
        run.counts[ch.topic] = run.counts.get(ch.topic, 0) + len(msgs)
        if type_name in FIELDS:
            cols = decode(msgs, type_name)
            own = cols["own"]
            # Files from before the loop stamped its frame_id hold no own rows: keep them all.
            if own.any() and not own.all():
                run.foreign[ch.topic] = int(np.count_nonzero(~own))
                cols = {name: col[own] for name, col in cols.items()}
            run.topics[ch.topic] = cols
    for ch in run.channels.values():
        run.counts.setdefault(ch.topic, 0)
    # The recorder counted every foreign message, also those beyond its per-topic byte cap.
    recorded = run.run_result.get("foreign")
    if isinstance(recorded, dict):
        for topic, n in recorded.items():
            if isinstance(n, int):
                run.foreign[topic] = max(run.foreign.get(topic, 0), n)
    ns = run.meta("namespace", topics.NAMESPACE)
    if isinstance(ns, str) and ns != topics.NAMESPACE:  # analysis addresses the loop topics by their default names
        run.namespace = ns
        for t in topics.RECORDED:
            if run.name(t) in run.topics:
                run.topics[t] = run.topics.pop(run.name(t))
            if run.name(t) in run.foreign:
                run.foreign[t] = run.foreign.pop(run.name(t))
    return run


# ---------------------------------------------------------------- CDR in bulk


def _align(pos: int, n: int) -> int:
    """CDR alignment, relative to the body after the 4-byte encapsulation header."""
    return 4 + -(-(pos - 4) // n) * n


def _layout(buf: bytes, fields: list[tuple[str, str]]) -> tuple[dict[str, tuple[str, int, int]],
                                                                 list[tuple[int, int]]] | None:
    """Field offsets of one little-endian CDR message, and the length words that fix them."""
    if len(buf) < 16 or buf[0] != 0 or buf[1] != 1:
        return None
    checks: list[tuple[int, int]] = []
    pos = 4 + 8  # builtin_interfaces/Time stamp
    (flen,) = struct.unpack_from("<I", buf, pos)
    checks.append((pos, flen))
    offs: dict[str, tuple[str, int, int]] = {"own": ("own", pos + 4, flen)}
    pos += 4 + flen
    for name, kind in fields:
        if kind in ("u64", "f64"):
            pos = _align(pos, 8)
            offs[name] = (kind + "s", pos, 1)
            pos += 8
        elif kind in ("u8", "bool"):
            offs[name] = (kind, pos, 1)
            pos += 1
        else:  # f64[]
            pos = _align(pos, 4)
            if pos + 4 > len(buf):
                return None
            (n,) = struct.unpack_from("<I", buf, pos)
            checks.append((pos, n))
            pos += 4
            if n:
                pos = _align(pos, 8)
            offs[name] = ("f64", pos, n)
            pos += 8 * n
        if pos > len(buf):
            return None
    if len(buf) - pos >= 8:
        return None
    return offs, checks


def _columns(block: np.ndarray, offs: dict[str, tuple[str, int, int]]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    rows = block.shape[0]
    for name, (kind, off, n) in offs.items():
        if kind == "own":  # header.frame_id == FRAME_ID (NUL-terminated string of n bytes)
            want = np.frombuffer(FRAME_ID.encode() + b"\0", dtype=np.uint8)
            out[name] = (np.all(block[:, off:off + n] == want, axis=1) if n == len(want)
                         else np.zeros(rows, dtype=bool))
        elif kind == "u64s":
            out[name] = np.ascontiguousarray(block[:, off:off + 8]).view("<u8").reshape(rows).astype(np.int64)
        elif kind == "f64s":
            out[name] = np.ascontiguousarray(block[:, off:off + 8]).view("<f8").reshape(rows)
        elif kind == "u8":
            out[name] = block[:, off].astype(np.int64)
        elif kind == "bool":
            out[name] = block[:, off] != 0
        else:
            out[name] = np.ascontiguousarray(block[:, off:off + 8 * n]).view("<f8").reshape(rows, n)
    return out


def _slow(msgs: list[bytes], type_name: str) -> list[dict[str, Any]]:
    from rclpy.serialization import deserialize_message

    from rsw_bringup.recorder import MSG_CLASSES

    cls = MSG_CLASSES[type_name]
    rows = []
    for data in msgs:
        m = deserialize_message(data, cls)
        row = {name: (np.asarray(getattr(m, name), dtype=np.float64) if kind == "f64[]" else getattr(m, name))
               for name, kind in FIELDS[type_name]}
        row["own"] = m.header.frame_id == FRAME_ID
        rows.append(row)
    return rows


def decode(msgs: list[bytes], type_name: str) -> dict[str, np.ndarray]:
    """Decode CDR payloads of one type into columns sorted by k (f64[] fields: NaN-padded 2-D)."""
    fields = FIELDS[type_name]
    lens = np.fromiter(map(len, msgs), dtype=np.int64, count=len(msgs))
    parts: list[dict[str, np.ndarray]] = []
    slow: list[bytes] = []
    for length in np.unique(lens):
        idx = np.flatnonzero(lens == length)
        group = [msgs[i] for i in idx]
        lay = _layout(group[0], fields)
        if lay is None or not _first_agrees(group[0], type_name, lay[0]):
            slow.extend(group)
            continue
        offs, checks = lay
        block = np.frombuffer(b"".join(group), dtype=np.uint8).reshape(len(group), int(length))
        ok = np.ones(len(group), dtype=bool)
        for off, want in checks:
            ok &= np.ascontiguousarray(block[:, off:off + 4]).view("<u4").reshape(-1) == want
        if not ok.all():
            slow.extend(group[i] for i in np.flatnonzero(~ok))
            block = block[ok]
        parts.append(_columns(block, offs))
    if slow:
        rows = _slow(slow, type_name)
        parts.append({name: (np.array([r[name] for r in rows]) if kind != "f64[]" else _pad([r[name] for r in rows]))
                      for name, kind in [*fields, ("own", "bool")]})
    return _merge(parts, fields)


def _first_agrees(buf: bytes, type_name: str, offs: dict[str, tuple[str, int, int]]) -> bool:
    """Cross-check a group's layout on its first message against rclpy's deserializer."""
    try:
        ref = _slow([buf], type_name)[0]
    except Exception:
        return False
    col = _columns(np.frombuffer(buf, dtype=np.uint8).reshape(1, -1), offs)
    for name, kind in [*FIELDS[type_name], ("own", "bool")]:
        got = col[name][0]
        if kind == "f64[]":
            if not np.array_equal(got, ref[name]):
                return False
        elif got != ref[name] and not (kind == "f64" and math.isnan(got) and math.isnan(ref[name])):
            return False
    return True


def _pad(rows: list[np.ndarray]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def _merge(parts: list[dict[str, np.ndarray]], fields: list[tuple[str, str]]) -> dict[str, np.ndarray]:
    fields = [*fields, ("own", "bool")]
    if not parts:
        return {name: (np.empty((0, 0)) if kind == "f64[]" else np.empty(0, dtype=np.int64 if kind != "bool" else bool))
                for name, kind in fields}
    out: dict[str, np.ndarray] = {}
    for name, kind in fields:
        cols = [p[name] for p in parts]
        if kind == "f64[]":
            width = max(c.shape[1] for c in cols)
            cols = [c if c.shape[1] == width else np.hstack([c, np.full((c.shape[0], width - c.shape[1]), np.nan)])
                    for c in cols]
            out[name] = np.vstack(cols)
        else:
            out[name] = np.concatenate(cols)
    order = np.argsort(out["k"], kind="stable")
    return {name: col[order] for name, col in out.items()}


# ---------------------------------------------------------------- the summary


def _changes(v: np.ndarray) -> int:
    return int(np.count_nonzero(v[1:] != v[:-1])) if len(v) > 1 else 0


def _async_steps(sk: np.ndarray, sigma: np.ndarray, ck: np.ndarray, sbar: np.ndarray) -> int:
    """Steps with sigma_bar(k) != sigma(k), k = 0 .. last control step.

    A k without a control message (a real-time DoS drop: the controller heard nothing) keeps the
    mode the controller held, as eq. (3) does; before the first message that is sigma(0). In
    lockstep every k has a message, so this is the plain comparison.
    """
    if not len(sk) or not len(ck):
        return 0
    sk, first_s = np.unique(sk, return_index=True)  # sorted; a repeated k counts once (its first message)
    ck, first_c = np.unique(ck, return_index=True)
    sig, held_mode = sigma[first_s], sbar[first_c]
    keep = sk <= ck[-1]
    sk, sig = sk[keep], sig[keep]
    idx = np.searchsorted(ck, sk, side="right") - 1
    held = np.where(idx >= 0, held_mode[np.maximum(idx, 0)], sig[0] if len(sig) else 0)
    return int(np.count_nonzero(sig != held))


def summarize(run: RunData) -> RunSummary:
    ev, ctl, st = (run.topics.get(t, {}) for t in (topics.EVENTS, topics.CONTROL, topics.STATE))
    dec = ev.get("deception", np.empty(0, dtype=bool))
    dos = ev.get("dos", np.empty(0, dtype=bool))
    sk, sigma = st.get("k", np.empty(0, dtype=np.int64)), st.get("mode", np.empty(0, dtype=np.int64))
    ck, sbar = ctl.get("k", np.empty(0, dtype=np.int64)), ctl.get("controller_mode", np.empty(0, dtype=np.int64))
    async_steps = _async_steps(sk, sigma, ck, sbar)
    x = run.states()
    sq = np.einsum("ij,ij->i", x, x) if x.size else np.empty(0)
    tail = sq[len(sq) - max(1, len(sq) // 4):] if len(sq) else sq
    sc = run.scenario_dict()
    stated_raw = sc.get("stated")
    stated: dict[str, Any] = stated_raw if isinstance(stated_raw, dict) else {}
    psi = stated.get("psi")
    counts = {run.name(t): run.counts.get(run.name(t), 0) for t in topics.RECORDED}
    counts.update(run.counts)
    distinct = {t: len(np.unique(run.column(t, "k"))) for t in (topics.STATE, topics.MEASUREMENT, topics.CONTROL,
                                                                 topics.EVENTS, topics.MONITOR)}
    mode = run.meta("mode", "lockstep")
    if mode == "realtime":  # dropped packets really are missing from measurement and control
        steps = min(distinct[topics.EVENTS], len(np.unique(run.column(topics.APPLIED, "k"))))
    else:
        steps = min(distinct[topics.CONTROL], distinct[topics.EVENTS], distinct[topics.MEASUREMENT])
        if run.name(topics.MONITOR) in run.counts:  # files from before the monitor have no such channel
            steps = min(steps, distinct[topics.MONITOR])
    planned = run.meta("steps", sc.get("steps"))
    result_complete = run.run_result.get("complete") is True
    complete = bool(not run.truncated and result_complete and planned is not None and steps == int(planned)
                    and distinct[topics.STATE] == int(planned) + 1)
    summary: RunSummary = {
        "file": str(run.path),
        "scenario": run.info.get("name", sc.get("name", "?")),
        "seed": run.meta("seed", sc.get("seed")),
        "run_index": run.meta("run_index"),
        "run_id": run.meta("run_id"),
        "law": run.meta("law", (sc.get("switching") or {}).get("law")),
        "sample_time": float(sc.get("sample_time", 1.0)),
        "steps": int(steps),
        "planned_steps": None if planned is None else int(planned),
        "topics": counts,
        "foreign_messages": dict(run.foreign),
        "foreign_publishers": _foreign_publishers(run),
        "deception_steps": int(np.count_nonzero(dec & ~dos)),
        "deception_attempts": int(np.count_nonzero(dec)),
        "dos_steps": int(np.count_nonzero(dos)),
        "async_steps": async_steps,
        "mode_switches": _changes(sigma),
        "strategy_changes": _changes(st.get("strategy", np.empty(0))),
        "final_k": int(sk[-1]) if len(sk) else None,
        "final_norm": float(math.sqrt(sq[-1])) if len(sq) else None,
        "tail_ms": float(tail.mean()) if len(tail) else None,
        "psi": None if psi is None else float(psi),
        "complete": complete,
        "truncated": run.truncated,
        "has_rsw_run": runinfo.RUN_RECORD in run.metadata,
        "namespace": run.namespace,
        "recorder_result": dict(run.run_result) or None,
        "stop_reason": run.stop_reason or None,
        "mode": mode,
        "monitor": _monitor(run, sc),
        "detector": _detector(run, sc),
    }
    return cast(RunSummary, {**summary, **_timing(run, mode)})


def _foreign_publishers(run: RunData) -> dict[str, list[ForeignPublisher]]:
    """The recorder's list of who else published on each topic (graph endpoints, not per message)."""
    listed = run.run_result.get("foreign_publishers")
    if not isinstance(listed, dict):
        return {}
    full = {run.name(t): t for t in topics.RECORDED}  # the loop's topics by their default names, as elsewhere
    return {full.get(topic, topic): [p for p in pubs if isinstance(p, dict)]
            for topic, pubs in listed.items() if isinstance(pubs, list)}


def _detector(run: RunData, sc: dict[str, Any]) -> DetectorSummary | None:
    """The hosted residual detector's alarms and largest statistic, when the run had one."""
    det = run.topics.get(topics.DETECTOR, {})
    if not len(det.get("k", ())):
        return None
    alarm, defined = np.asarray(det["alarm"], dtype=bool), np.asarray(det["defined"], dtype=bool)
    stat = np.asarray(det["statistic"], dtype=np.float64)
    ks = np.asarray(det["k"])
    kind = (sc.get("detector") or {}).get("kind")
    return {"kind": None if kind is None else str(kind), "threshold": float(det["threshold"][-1]),
            "tested": int(np.count_nonzero(np.asarray(det["tested"], dtype=bool))),
            "alarms": int(np.count_nonzero(alarm)), "first_alarm_k": int(ks[alarm][0]) if alarm.any() else None,
            "max_statistic": float(stat[defined].max()) if defined.any() else None}


def _monitor(run: RunData, sc: dict[str, Any]) -> MonitorSummary | None:
    """The online monitor's final estimates against the design rates, and its alarm history."""
    mon = run.topics.get(topics.MONITOR, {})
    if not len(mon.get("k", ())):
        return None
    last = {name: mon[name][-1].item() for name in mon if name not in ("own",) and mon[name].ndim == 1}
    att = sc.get("attack") or {}
    des = sc.get("design") or {}
    al = run.topics.get(topics.ALARM, {})
    alarms: list[AlarmEvent] = [{"k": int(k), "kind": ALARM_NAMES.get(int(kind), str(int(kind))), "raised": bool(r),
               "estimate": float(e), "low": float(lo), "high": float(hi), "design": float(d)}
              for k, kind, r, e, lo, hi, d in zip(al.get("k", []), al.get("kind", []), al.get("raised", []),
                                                  al.get("estimate", []), al.get("low", []), al.get("high", []),
                                                  al.get("design", []), strict=False)]
    return {
        "k": last["k"], "design_alpha_bar": des.get("alpha_bar", att.get("alpha_bar")),
        "design_beta_bar": des.get("beta_bar", att.get("beta_bar")),
        "dos_rate": last["dos_rate"], "dos_ci95": [last["dos_low"], last["dos_high"]],
        "deception_rate": last["deception_rate"], "deception_ci95": [last["deception_low"], last["deception_high"]],
        "tested": last["tested"], "flagged": last["flagged"], "beyond_bound": last["beyond_bound"],
        "alarm_now": [n for b, n in ALARM_NAMES.items() if last["alarm"] & b],
        "alarms": alarms,
        "steps_with_alarm": {n: int(np.count_nonzero(mon["alarm"] & b)) for b, n in ALARM_NAMES.items()},
    }


def _timing(run: RunData, mode: str) -> TimingSummary:
    """Real-time runs: deadline misses (DoS drops among them) and step-period jitter."""
    if mode != "realtime":
        return {}
    miss = run.column(topics.APPLIED, "deadline_miss").astype(bool)
    ticks = run.column(topics.APPLIED, "tick_ns").astype(np.int64)
    dos = run.column(topics.EVENTS, "dos").astype(bool)
    period_ms = float(run.meta("period_ms", 0.0))
    n = min(len(miss), len(dos))
    late = miss[:n] & ~dos[:n]  # a miss that no DoS explains: the graph was too slow
    jitter = np.abs(np.diff(ticks) / 1e6 - period_ms) if len(ticks) > 1 else np.empty(0)
    return {
        "period_ms": period_ms,
        "on_miss": run.meta("on_miss"),
        "deadline_misses": int(np.count_nonzero(miss)),
        "deadline_misses_without_dos": int(np.count_nonzero(late)),
        "miss_rate_without_dos": float(late.mean()) if n else None,
        "jitter_ms_p50": float(np.percentile(jitter, 50)) if len(jitter) else None,
        "jitter_ms_p99": float(np.percentile(jitter, 99)) if len(jitter) else None,
        "jitter_ms_max": float(jitter.max()) if len(jitter) else None,
    }


def inspect(path: str | Path) -> RunSummary:
    """Summary of one recorded run (see the module docstring); raises InspectError for non-MCAP input."""
    return summarize(read_columns(path))


def foreign_summary(run: RunData) -> dict[str, Any]:
    """What `ros2 bag info` tells about an MCAP file that is not an rsw run: topics, types, counts."""
    types = {ch.topic: (run.schemas[ch.schema_id].name if ch.schema_id in run.schemas else "") for ch in
             run.channels.values()}
    formats = {ch.topic: ch.message_encoding for ch in run.channels.values()}
    start = end = None
    if not run.truncated:
        from mcap.reader import make_reader

        with open(run.path, "rb") as f:
            summary = make_reader(f).get_summary()
        if summary is not None and summary.statistics is not None and summary.statistics.message_count:
            start, end = summary.statistics.message_start_time, summary.statistics.message_end_time
    return {
        "file": str(run.path),
        "rsw_run": False,
        "profile": run.header.profile if run.header else None,
        "library": run.header.library if run.header else None,
        "messages": sum(run.counts.values()),
        "start_ns": start,
        "duration_s": None if start is None or end is None else (end - start) / 1e9,
        "rosbag2_metadata": "rosbag2" in run.metadata,
        "truncated": run.truncated,
        "topics": [{"name": t, "type": types.get(t, ""), "count": n, "serialization_format": formats.get(t, "")}
                   for t, n in sorted(run.counts.items())],
    }


def format_foreign(s: dict[str, Any]) -> str:
    """The foreign-file summary in `ros2 bag info`'s shape."""
    dur = "-" if s["duration_s"] is None else f"{s['duration_s']:.6g} s"
    lines = [f"{s['file']}: not an rsw run (no rsw_run metadata); an MCAP file of profile "
             f"{s['profile']!r} written by {s['library']!r}" + (" (TRUNCATED)" if s["truncated"] else ""),
             f"  Duration:    {dur}", f"  Messages:    {s['messages']}",
             f"  Topics:      {len(s['topics'])}"]
    width = max((len(t["name"]) for t in s["topics"]), default=0)
    lines += [f"    {t['name']:<{width}}  | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}" for t in s["topics"]]
    return "\n".join(lines)


def inspect_columns(path: str | Path) -> tuple[RunSummary, RunData]:
    """The summary and the columns it was computed from (for plots and aggregates)."""
    run = read_columns(path)
    return summarize(run), run


def _num(v: Any, fmt: str = ".6g") -> str:
    return "-" if v is None else format(v, fmt)


def format_summary(s: RunSummary) -> str:
    """The inspect summary as a few human-readable lines."""
    state = "complete" if s["complete"] else ("TRUNCATED (no summary/footer; read up to its last complete chunk)"
                                              if s["truncated"] else "INCOMPLETE (stopped before its planned steps)")
    st = s["sample_time"]
    if s["mode"] == "realtime":  # the plant stepped on a wall-clock timer, not at the scenario's sample time
        period = s.get("period_ms")
        timing = f"real time, one step per {period:g} ms of wall clock" if period else "real time"
    else:
        timing = f"lockstep, {s['steps'] * st:.6g} s of simulated time at {st:g} s/step"
    lines = [
        f"{s['file']}",
        f"  scenario:    {s['scenario']}  seed {s['seed']}  law {s['law']}  run index {s['run_index']}",
        f"  steps:       {s['steps']} of {s['planned_steps'] if s['planned_steps'] is not None else '?'} planned "
        f"({timing})  -> {state}",
        "  topics:      " + ", ".join(f"{t} {n}" for t, n in s["topics"].items()),
        f"  attacks:     {s['deception_steps']} deception steps delivered ({s['deception_attempts']} attempted), "
        f"{s['dos_steps']} DoS steps",
        f"  switching:   {s['mode_switches']} mode switches, {s['async_steps']} asynchronous steps "
        f"(sigma_bar != sigma), {s['strategy_changes']} strategy changes",
        f"  state:       final ||x|| = {_num(s['final_norm'])}, tail mean ||x||^2 = {_num(s['tail_ms'])}"
        + (f", psi = {s['psi']:.6g}" if s["psi"] is not None else ""),
    ]
    if s["mode"] == "realtime" and "deadline_misses" in s:
        lines.append(
            f"  real time:   {s['deadline_misses']} deadline misses ({s['deadline_misses_without_dos']} without DoS, "
            f"rate {_num(s.get('miss_rate_without_dos'), '.4f')}), period jitter p50 "
            f"{_num(s.get('jitter_ms_p50'), '.3f')} ms, p99 {_num(s.get('jitter_ms_p99'), '.3f')} ms, "
            f"max {_num(s.get('jitter_ms_max'), '.3f')} ms; on a miss: {s.get('on_miss')}")
    m = s.get("monitor")
    if m:
        raised = [a for a in m["alarms"] if a["raised"]]
        first: dict[str, int] = {}
        for a in raised:
            first.setdefault(a["kind"], a["k"])
        lines.append(
            f"  monitor:     DoS rate {_num(m['dos_rate'], '.4f')} [{_num(m['dos_ci95'][0], '.4f')}, "
            f"{_num(m['dos_ci95'][1], '.4f')}] (design {_num(m['design_beta_bar'])}), deception "
            f"{_num(m['deception_rate'], '.4f')} [{_num(m['deception_ci95'][0], '.4f')}, "
            f"{_num(m['deception_ci95'][1], '.4f')}] of {m['tested']} tested (design {_num(m['design_alpha_bar'])}), "
            f"{m['beyond_bound']} beyond the bound")
        lines.append("  alarms:      " + (", ".join(f"{kind} first at k={k}" for kind, k in first.items())
                                          + f"; now: {', '.join(m['alarm_now']) or 'none'}" if raised else "none"))
    d = s.get("detector")
    if d:
        lines.append(f"  detector:    {d['kind']} (threshold {_num(d['threshold'])}): {d['alarms']} alarms in "
                     f"{d['tested']} tested slots" + (f", first at k={d['first_alarm_k']}" if d["alarms"] else "")
                     + f"; max statistic {_num(d['max_statistic'])}")
    if s["foreign_messages"]:
        lines.append("  foreign:     " + ", ".join(f"{t} {n}" for t, n in s["foreign_messages"].items())
                     + " (not the run's own: recorded apart, not counted as steps)")
    for t, pubs in s.get("foreign_publishers", {}).items():
        lines.append(f"  other publishers on {t}: " + ", ".join(f"{p['node']} (gid {p['gid']}, {p['reliability']})"
                                                             for p in pubs))
    if s["stop_reason"] and s["truncated"]:
        lines.append(f"  read ended:  {s['stop_reason']}")
    return "\n".join(lines)
