"""Recover a truncated rsw MCAP file (writer killed) into a valid, indexed MCAP file.

Everything that made it to disk up to the last complete chunk is kept as it was: the header's
profile, the schemas, the channels with their metadata (offered_qos_profiles), every message
(data, log and publish time, sequence) and the metadata records ('rsw_run' if it survived).
An 'rsw_result' record is (re)written with complete=false and recovered=true, so the result
opens with rosbags' AnyReader and with mcap + mcap-ros2-support like any recorded run.
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from rsw_analysis.inspect_run import InspectError, _check_mcap, read_columns, summarize
from rsw_bringup import runinfo

CHUNK_BYTES = 256 * 1024


class RecoverError(ValueError):
    """The source cannot be recovered (not an MCAP file, not truncated, same path as the output)."""


def recover(src: str | Path, dst: str | Path, *, force: bool = False) -> int:
    """Rewrite what survived of `src` into `dst`; returns the number of messages written.

    Refuses an intact source (it has its summary and footer) unless force=True.
    """
    s, d = Path(src), Path(dst)
    try:
        _check_mcap(s)
    except InspectError as exc:
        raise RecoverError(str(exc)) from None
    if d.exists() and d.resolve() == s.resolve():
        raise RecoverError("the output must be a different file than the input")
    run = read_columns(s)
    if not run.truncated and not force:
        raise RecoverError(f"'{s}' is not truncated (it has its summary and footer); nothing to recover")
    summary = summarize(run)

    header: Header | None = None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: list[Metadata] = []
    messages: list[Message] = []
    try:
        with open(s, "rb") as f:
            for rec in StreamReader(f).records:
                if isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Channel):
                    channels.setdefault(rec.id, rec)
                elif isinstance(rec, Schema):
                    schemas.setdefault(rec.id, rec)
                elif isinstance(rec, Metadata):
                    metadata.append(rec)
                elif isinstance(rec, Header):
                    header = rec
    except Exception:  # the cut: everything before it is what we recover
        pass

    tmp = d.with_name(d.name + ".part")
    d.parent.mkdir(parents=True, exist_ok=True)
    with open(tmp, "wb") as out:
        w = Writer(out, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        w.start(profile=header.profile if header else "ros2", library=header.library if header else "rsw recover")
        sid = {0: 0}
        for old in sorted(schemas):
            sc = schemas[old]
            sid[old] = w.register_schema(name=sc.name, encoding=sc.encoding, data=sc.data)
        cid: dict[int, int] = {}
        for old in sorted(channels):
            ch = channels[old]
            if ch.schema_id not in sid:  # its schema was lost with the cut: unreadable, skip it
                continue
            cid[old] = w.register_channel(topic=ch.topic, message_encoding=ch.message_encoding,
                                          schema_id=sid[ch.schema_id], metadata=dict(ch.metadata))
        original_result: dict[str, str] | None = None
        for m in metadata:
            if m.name == runinfo.RESULT_RECORD:
                original_result = dict(m.metadata)
                continue
            w.add_metadata(m.name, dict(m.metadata))
        written = 0
        for msg in messages:
            if msg.channel_id not in cid:
                continue
            w.add_message(cid[msg.channel_id], log_time=msg.log_time, data=msg.data,
                          publish_time=msg.publish_time, sequence=msg.sequence)
            written += 1
        result = runinfo.RunResult(complete=False, recovered=True, steps_recorded=summary["steps"],
                                   counts=summary["topics"], recovered_from=str(s))
        if original_result is not None:
            result["original_result"] = original_result
        w.add_metadata(runinfo.RESULT_RECORD, runinfo.encode(result))
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    tmp.replace(d)
    return written
