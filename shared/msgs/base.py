"""Message base types: the header, 2D poses, and how numpy arrays travel.

Every message is a frozen msgspec Struct encoded as a msgpack map. Its ``type`` field carries
``"<TypeName>/<schema version>"``, so a payload of the wrong type or an old version is rejected
by the decoder instead of being misread. Arrays travel as raw little-endian bytes with their
dtype and shape (``{"dtype": "<f4", "shape": [1081], "data": b"..."}``); large byte grids are
zlib-compressed on the wire (``"codec": "zlib"``), transparently.
"""

from __future__ import annotations

import math
import zlib
from typing import ClassVar

import msgspec
import numpy as np

# Arrays at least this large (bytes) with a 1-byte dtype are compressed on the wire.
COMPRESS_MIN_BYTES = 256 * 1024
# Default bound of a message on the wire and of any array it carries once inflated (see MAX_BYTES).
DEFAULT_MAX_BYTES = 1 << 20


class Header(msgspec.Struct, frozen=True):
    """Stamp (integer ns of the deployment's clock), coordinate frame and robot id."""

    stamp_ns: int = 0
    frame: str = ""
    robot: str = ""


# A pose farther out than this is no place in a building (and its cell index overflows int32).
MAX_POSITION_M = 1e5


class Pose2D(msgspec.Struct, frozen=True):
    """A planar pose: x, y [m] and yaw [rad] in some frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    RULES: ClassVar[tuple] = (
        lambda p: (
            None if abs(p.x) <= MAX_POSITION_M else ("x", f"must lie within +-{MAX_POSITION_M:g} m")
        ),
        lambda p: (
            None if abs(p.y) <= MAX_POSITION_M else ("y", f"must lie within +-{MAX_POSITION_M:g} m")
        ),
        lambda p: (
            None
            if abs(p.yaw) <= MAX_POSITION_M
            else ("yaw", f"must lie within +-{MAX_POSITION_M:g} rad")
        ),
    )

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


class Message(msgspec.Struct, frozen=True, kw_only=True, tag_field="type"):
    """Base of every bus message. Subclasses declare ``tag="Name/version"``.

    ``MAX_BYTES`` bounds a payload of this type on the wire (checked before decoding) and each of
    its arrays once inflated; ``RULES`` are its value rules (``shared.msgs.rules``), checked by
    ``codec.decode`` after the wire types.
    """

    MAX_BYTES: ClassVar[int] = DEFAULT_MAX_BYTES
    RULES: ClassVar[tuple] = ()

    header: Header = Header()

    @classmethod
    def type_name(cls) -> str:
        return cls.__struct_config__.tag.split("/")[0]

    @classmethod
    def schema_version(cls) -> int:
        return int(cls.__struct_config__.tag.split("/")[1])

    def __eq__(self, other: object) -> bool:  # numpy-aware equality
        if type(self) is not type(other):
            return NotImplemented
        return all(
            values_equal(getattr(self, f), getattr(other, f)) for f in self.__struct_fields__
        )

    def __hash__(self) -> int:
        return id(self)


def values_equal(a: object, b: object) -> bool:
    """Equality that understands numpy arrays, NaN floats and nested structs/lists."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        return (
            a.dtype == b.dtype
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
        )
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(values_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(values_equal(a[k], b[k]) for k in a)
    if isinstance(a, msgspec.Struct) and isinstance(b, msgspec.Struct):
        if type(a) is not type(b):
            return False
        return all(values_equal(getattr(a, f), getattr(b, f)) for f in a.__struct_fields__)
    return a == b


def encode_array(arr: np.ndarray) -> dict:
    """numpy array -> wire dict (little-endian raw bytes + dtype + shape)."""
    a = arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)
    dt = a.dtype
    if dt.byteorder == ">" or (dt.byteorder == "=" and not np.little_endian):
        a = a.astype(dt.newbyteorder("<"))
        dt = a.dtype
    data = a.tobytes()
    out = {"dtype": dt.str, "shape": list(a.shape), "data": data}
    if a.dtype.itemsize == 1 and len(data) >= COMPRESS_MIN_BYTES:
        out["data"] = zlib.compress(data, 1)
        out["codec"] = "zlib"
    return out


_ALLOWED_KINDS = "biuf"
_DTYPES: dict[str, np.dtype] = {}  # parsed dtype strings (decode is on every sensor message's path)


def _dtype(spec: object) -> np.dtype:
    dt = _DTYPES.get(spec) if isinstance(spec, str) else None
    if dt is None:
        dt = np.dtype(spec)  # type: ignore[call-overload]
        if dt.kind not in _ALLOWED_KINDS:
            raise TypeError(f"unsupported array dtype {dt.str!r}")
        if isinstance(spec, str) and len(_DTYPES) < 256:
            _DTYPES[spec] = dt
    return dt


def decode_array(obj: object, max_bytes: int = DEFAULT_MAX_BYTES) -> np.ndarray:
    """Wire dict -> numpy array (read-only view of the payload); raises ValueError/TypeError on
    anything malformed. The declared size must fit ``max_bytes``, and compressed data is inflated
    at most to that declared size, so a small payload can never cost more memory than it says."""
    if not isinstance(obj, dict):
        raise TypeError(f"expected an array map, got {type(obj).__name__}")
    try:
        dtype = _dtype(obj["dtype"])
        shape = obj["shape"]
        data = obj["data"]
    except KeyError as exc:
        raise ValueError(f"array map lacks {exc}") from None
    if type(shape) is not list:
        raise TypeError(f"bad array shape {shape!r}")
    n = 1
    for s in shape:
        if type(s) is not int or s < 0:
            raise ValueError(f"bad array shape {shape!r}: need non-negative integers")
        n *= s
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"array data must be bytes, got {type(data).__name__}")
    need = n * dtype.itemsize
    if need > max_bytes:
        raise ValueError(
            f"array shape {tuple(shape)} of {dtype.str} needs {need} bytes, "
            f"over the {max_bytes} byte limit"
        )
    codec = obj.get("codec") if len(obj) > 3 else None
    if codec == "zlib":
        data = _inflate(data, need)
    elif codec:
        raise ValueError(f"unknown array codec {codec!r}")
    if need != len(data):
        raise ValueError(
            f"array data has {len(data)} bytes, shape {tuple(shape)} of {dtype.str} needs {need}"
        )
    arr = np.frombuffer(data, dtype=dtype).reshape(shape)
    return arr if dtype.isnative else arr.astype(dtype.newbyteorder("="))


def _inflate(data: bytes | bytearray | memoryview, need: int) -> bytes:
    """zlib data inflated to at most ``need`` + 1 bytes (one more shows that it does not fit)."""
    d = zlib.decompressobj()
    try:
        out = d.decompress(data, need + 1)
    except zlib.error as exc:
        raise ValueError(f"corrupt zlib array data: {exc}") from None
    if len(out) > need or d.unconsumed_tail:
        raise ValueError(f"zlib array data inflates past its declared {need} bytes")
    return out
