"""msgpack encoding and validating decoding of every bus message.

``encode(msg) -> bytes`` and ``decode(payload, LaserScan, key=...)``. Any payload that is not
msgpack, carries another type or schema version, lacks / mistypes a field, is larger than its
type's ``MAX_BYTES`` or breaks one of its value rules (``shared.msgs.rules``: a NaN, a zero
resolution, an array of the wrong shape) raises one ``DecodeError`` that names the key, the
expected type, the field where one is to blame, and the reason. Nothing else escapes.
"""

from __future__ import annotations

from functools import partial
from typing import Any, TypeVar

import msgspec
import numpy as np

from shared.msgs import ALL_MESSAGE_TYPES, Message
from shared.msgs.base import decode_array, encode_array
from shared.msgs.rules import first_problem

M = TypeVar("M", bound=Message)


class DecodeError(ValueError):
    """A payload that cannot be decoded into the expected message type."""

    def __init__(self, key: str, expected: str, reason: str, field: str = "") -> None:
        where = f"{field}: " if field else ""
        super().__init__(f"cannot decode {expected} on {key or '<no key>'}: {where}{reason}")
        self.key = key
        self.expected = expected
        self.reason = f"{where}{reason}"
        self.field = field


def _enc_hook(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return encode_array(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


def _dec_hook(max_bytes: int, typ: type, obj: Any) -> Any:
    if typ is np.ndarray:
        return decode_array(obj, max_bytes)
    raise NotImplementedError(f"no decoder for {typ}")


_encoder = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
_decoders: dict[Any, msgspec.msgpack.Decoder] = {}
_ANY = ALL_MESSAGE_TYPES  # sentinel key for the union decoder
TYPES_BY_NAME: dict[str, type[Message]] = {t.type_name(): t for t in ALL_MESSAGE_TYPES}
MAX_ANY_BYTES = max(t.MAX_BYTES for t in ALL_MESSAGE_TYPES)


def _decoder_for(typ: Any) -> msgspec.msgpack.Decoder:
    dec = _decoders.get(typ)
    if dec is None:
        target = typ if typ is not _ANY else _union()
        limit = typ.MAX_BYTES if typ is not _ANY else MAX_ANY_BYTES
        dec = msgspec.msgpack.Decoder(target, dec_hook=partial(_dec_hook, limit))
        _decoders[typ] = dec
    return dec


def _union() -> Any:
    from functools import reduce
    from operator import or_

    return reduce(or_, ALL_MESSAGE_TYPES)


def encode(msg: Message) -> bytes:
    """Encode a message as msgpack bytes (a map with its ``type`` tag)."""
    return _encoder.encode(msg)


def decode(
    payload: bytes | bytearray | memoryview,
    typ: type[M],
    key: str = "",
    *,
    check_values: bool = True,
) -> M:
    """Decode ``payload`` as ``typ``; raise DecodeError (never anything else) when it is not one.

    ``check_values=False`` skips the value rules (wire round-trip tests); the size limit and
    the bounded inflation of arrays always apply."""
    msg = _decode(payload, typ, typ.__name__, typ.MAX_BYTES, key)
    return _checked(msg, key, typ.__name__) if check_values else msg


def decode_any(
    payload: bytes | bytearray | memoryview, key: str = "", *, check_values: bool = True
) -> Message:
    """Decode a payload of any known message type (used by the recorder and log tools)."""
    msg = _decode(payload, _ANY, "any message", MAX_ANY_BYTES, key)
    return _checked(msg, key, type(msg).__name__) if check_values else msg


def _decode(
    payload: bytes | bytearray | memoryview, typ: Any, name: str, max_bytes: int, key: str
) -> Any:
    if len(payload) > max_bytes:
        raise DecodeError(
            key, name, f"payload of {len(payload)} bytes is over the {max_bytes} byte limit"
        )
    try:
        return _decoder_for(typ).decode(payload)
    except (
        msgspec.DecodeError,
        msgspec.ValidationError,
        ValueError,
        TypeError,
        NotImplementedError,
    ) as exc:
        raise DecodeError(key, name, _reason(exc)) from None
    except Exception as exc:  # noqa: BLE001 - the contract is "only DecodeError escapes"
        raise DecodeError(key, name, f"{type(exc).__name__}: {exc}") from None


def _checked(msg: M, key: str, name: str) -> M:
    try:
        problem = first_problem(msg)
    except (
        ValueError,
        TypeError,
        AttributeError,
        OverflowError,
    ) as exc:  # a rule that cannot even be evaluated
        raise DecodeError(key, name, f"{type(exc).__name__}: {exc}") from None
    if problem is not None:
        raise DecodeError(key, name, problem[1], field=problem[0])
    return msg


def peek_type(payload: bytes | bytearray | memoryview) -> str:
    """The ``type`` tag ("LaserScan/1") of a payload without decoding it fully; "" if none."""
    try:
        head = msgspec.msgpack.decode(payload, type=dict[str, msgspec.Raw])
        tag = msgspec.msgpack.decode(head["type"]) if "type" in head else ""
        return tag if isinstance(tag, str) else ""
    except (msgspec.DecodeError, msgspec.ValidationError, TypeError, KeyError):
        return ""


def to_builtins(msg: Message) -> Any:
    """A JSON-friendly view of a message (arrays become lists, bytes become their length)."""

    def hook(obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, np.generic):
            return obj.item()
        raise NotImplementedError(type(obj).__name__)

    return _json_view(msgspec.to_builtins(msg, enc_hook=hook))


def _json_view(obj: Any) -> Any:
    if isinstance(obj, str) and len(obj) > 4096:
        return f"<{len(obj)} chars>"
    if isinstance(obj, dict):
        return {k: _json_view(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_json_view(v) for v in obj]
    return obj


def json_schema(typ: type[Message]) -> dict:
    """A JSON schema of a message type's fields (arrays are described as objects)."""

    def schema_hook(t: type) -> dict:
        if t is np.ndarray:
            return {
                "type": "object",
                "description": "numpy array: little-endian raw bytes with dtype and shape",
                "properties": {
                    "dtype": {"type": "string"},
                    "shape": {"type": "array"},
                    "data": {"type": "string", "contentEncoding": "base64"},
                },
            }
        raise NotImplementedError(t)

    return msgspec.json.schema(typ, schema_hook=schema_hook)


def _reason(exc: Exception) -> str:
    text = str(exc) or type(exc).__name__
    return text.splitlines()[0][:300]
