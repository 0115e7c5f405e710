"""Origin of the loop's messages: a per-run key tags every message its own nodes publish.

DDS here cannot say who sent a sample: rclpy 7.1.6's MessageInfo has no publisher GID (its keys
are source/received timestamps and sequence numbers) and its EventsExecutor passes no
MessageInfo at all (a two-argument callback fails with SystemError), and the wheels have no
DDS-Security. So the launcher hands every node of the run a random key out of band (the
environment variable ENV, never a parameter or a topic), and each own message carries a
keyed BLAKE2b MAC (8 bytes, as hex) of its topic and its untagged bytes inside header.frame_id:
"rsw" + 16 hex digits instead of "rsw". The tag's length is a multiple of 8, so removing it
restores exactly the bytes of the untagged message (same CDR alignment after frame_id): the
recorder writes those, and a recorded own message is byte for byte what it was before tags
(rsw_graph.codec writes the untagged bytes with zeroed padding, so they are reproducible).
A peer on the domain sees tags but cannot make one for other contents without the key;
replaying an own message is caught by the step-index checks (and the recorder's).
"""

from __future__ import annotations

import hashlib
import hmac
import os

ENV = "RSW_RUN_KEY"  # hex; unset: untagged messages, origin unknown (a node started by hand)
TAG_LEN = 16  # hex digits of the tag; a multiple of 8 keeps the CDR layout after frame_id
_PLAIN = b"rsw"  # topics.FRAME_ID (kept free of rclpy imports)
_LEN_AT = 12  # CDR: 4-byte encapsulation, 8-byte stamp, then frame_id's uint32 length


def key_from_env() -> bytes | None:
    raw = os.environ.get(ENV, "")
    try:
        return bytes.fromhex(raw) if raw else None
    except ValueError:
        return None


def new_key() -> str:
    return os.urandom(32).hex()


def _tag(key: bytes, topic: str, plain: bytes) -> bytes:
    # DDS pads a payload to 4 bytes and says so in the encapsulation options (bytes 2-3): the MAC
    # covers the body without its trailing zeros, the same on both ends whatever the padding.
    body = plain[4:].rstrip(b"\0")
    h = hashlib.blake2b(topic.encode() + b"\0" + plain[:2] + body, digest_size=TAG_LEN // 2, key=key)  # a MAC
    return h.hexdigest().encode()


def _order(data: bytes) -> str:
    return "little" if data[1] == 1 else "big"


def sign(key: bytes, topic: str, plain: bytes) -> bytes:
    """The tagged form of an own message serialized with frame_id "rsw" (topic: its relative name)."""
    order = _order(plain)
    return (plain[:_LEN_AT] + (len(_PLAIN) + 1 + TAG_LEN).to_bytes(4, order) + _PLAIN  # type: ignore[arg-type]
            + _tag(key, topic, plain) + plain[_LEN_AT + 4 + len(_PLAIN):])


def verify(key: bytes, topic: str, data: bytes) -> bytes | None:
    """The untagged bytes of an own message, or None when `data` is not one (foreign, forged, changed)."""
    if len(data) < _LEN_AT + 4 + len(_PLAIN) + TAG_LEN + 1:
        return None
    order = _order(data)
    if int.from_bytes(data[_LEN_AT:_LEN_AT + 4], order) != len(_PLAIN) + 1 + TAG_LEN:  # type: ignore[arg-type]
        return None
    at = _LEN_AT + 4
    if data[at:at + len(_PLAIN)] != _PLAIN:
        return None
    got = data[at + len(_PLAIN):at + len(_PLAIN) + TAG_LEN]
    plain = data[:_LEN_AT] + (len(_PLAIN) + 1).to_bytes(4, order) + _PLAIN + data[at + len(_PLAIN) + TAG_LEN:]  # type: ignore[arg-type]
    return plain if hmac.compare_digest(got, _tag(key, topic, plain)) else None


def _gate_mac(key: bytes, text: str) -> str:
    return hashlib.blake2b(b"ready\0" + text.encode(), digest_size=TAG_LEN // 2, key=key).hexdigest()


GATE_KINDS = ("hello", "ready")


def gate_token(key: bytes | None, kind: str, name: str, run_id: str, prefix: str) -> str:
    """What a node says on the start gate (/rsw/ready), MACed under the run key.

    `hello` at start: its name, the run id and its participant's GUID prefix (hex), so its peers
    count only endpoints of the run's participants as matched (a decoy endpoint no longer opens a
    gate); `ready` once its own endpoints matched. The gate used to open on names alone, so a peer
    that said "rsw_attacker" started a plant that was alone (issue 21). Without a key (nodes
    started by hand) the run id is all there is.
    """
    text = f"{kind} {name} {run_id} {prefix or '-'}"
    return text if key is None else f"{text} {_gate_mac(key, text)}"


def gate_fields(key: bytes | None, token: str, run_id: str) -> tuple[str, str, str] | None:
    """(kind, node name, participant prefix or '') of a token for this run, or None (another run's, forged)."""
    text = token
    if key is not None:
        text, _, mac = token.rpartition(" ")
        if not hmac.compare_digest(mac.encode(), _gate_mac(key, text).encode()):
            return None
    parts = text.split(" ")
    if len(parts) != 4 or parts[0] not in GATE_KINDS or not parts[1] or parts[2] != run_id:
        return None
    kind, name, _rid, prefix = parts
    return kind, name, "" if prefix == "-" else prefix
