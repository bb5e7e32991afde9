"""liftnav messages as JSON, with a JSON schema that says exactly what is written.

Foxglove reads a ``json`` channel through its schema (``@foxglove/mcap-support``
``parseJsonSchema``), and that parser accepts a narrow subset: the root and every nested struct
``"type": "object"`` with ``properties``; each field one ``type`` (boolean, string - optionally
``contentEncoding: base64`` -, number, integer, object, array); array items of one type that is not
itself an array; no ``$ref``, no ``anyOf``, no ``null``. Schema and encoder are built here from the
same msgspec type information, so they cannot drift apart, and they keep to that subset:

- ``None`` (an optional field that is unset) is left out: the key is absent, the schema does not
  list it as required;
- JSON has no NaN or infinity: a non-finite float field is left out, and a non-finite element of
  a number array is written as 0 (a LaserScan range of 0 is below ``range_min``: no return);
- bytes are base64 strings (``contentEncoding: base64``; Foxglove shows them as a byte array);
- numpy arrays are written by field: ``LaserScan.ranges`` as a number array (rounded to 0.1 mm),
  ``Path.poses`` as
  an array of ``{x, y, yaw}`` objects, and the big ones (``OccupancyGrid.data``,
  ``RGBDFrame.depth_mm``, any array not listed) as ``{dtype, shape, data}`` with the raw
  little-endian bytes base64-encoded, as on the wire but never compressed;
- the camera's pixels (``RGBDFrame.rgb_jpeg`` and ``depth_mm``) are left out of the mirror
  (``ELIDED``): the image is on the derived ``/<robot>/camera/image`` (and the depth on
  ``/<robot>/camera/depth`` when asked for), and base64 copies of them would triple the export.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Callable
from functools import cache
from typing import Any

import msgspec
import msgspec.inspect as mi
import numpy as np

from shared.msgs import Message

SCHEMA_PREFIX = "liftnav."

# How each numpy field is written: "list" (1-D number array), a tuple of column names (rows of
# an (N, k) array as objects), or "packed" ({dtype, shape, data: base64}).
ARRAY_LAYOUT: dict[tuple[str, str], str | tuple[str, ...]] = {
    ("LaserScan", "ranges"): "list",
    ("Path", "poses"): ("x", "y", "yaw"),
    ("OccupancyGrid", "data"): "packed",
    ("RGBDFrame", "depth_mm"): "packed",
}

LIST_DECIMALS = (
    4  # number arrays (scan ranges [m]) are rounded to 0.1 mm: float32 noise, half the text
)
# Fields the JSON mirror leaves out (the schema still names them, not required), with where to look.
ELIDED: dict[tuple[str, str], str] = {
    ("RGBDFrame", "rgb_jpeg"): "left out of the JSON mirror: the image is on /<robot>/camera/image",
    ("RGBDFrame", "depth_mm"): "left out of the JSON mirror: the depth is on /<robot>/camera/depth",
}
_OMIT = object()  # an encoder's "leave this key out"

Encoder = Callable[[Any], Any]


def schema_name(typ: type[Message]) -> str:
    """``liftnav.LaserScan`` (the version is in the schema's title and the ``type`` field)."""
    return SCHEMA_PREFIX + typ.type_name()


# -- schema -------------------------------------------------------------------------------------
@cache
def json_schema(typ: type[Message]) -> dict:
    """The JSON schema of ``typ``'s JSON form: an object root, every nested struct inlined."""
    info = mi.type_info(typ)
    schema = _struct_schema(info, typ.type_name())
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = typ.__struct_config__.tag
    return schema


def _struct_schema(info: mi.StructType, owner: str) -> dict:
    props: dict[str, dict] = {}
    required: list[str] = []
    if info.tag_field:
        props[info.tag_field] = {"type": "string", "const": info.tag, "description": "type/version"}
        required.append(info.tag_field)
    for f in _ordered(info.fields):
        sch, always = _field_schema(f.type, owner, f.name)
        props[f.encode_name] = sch
        if always:
            required.append(f.encode_name)
    out = {"type": "object", "properties": props, "required": required}
    doc = (info.cls.__doc__ or "").strip()
    if doc and not doc.startswith(("Message", "Struct")):
        out["description"] = doc.splitlines()[0]
    return out


def _ordered(fields: tuple[mi.Field, ...]) -> list[mi.Field]:
    """The header first (it is declared last, on the base class), then the fields in order."""
    return sorted(fields, key=lambda f: f.name != "header")


def _field_schema(t: mi.Type, owner: str, name: str) -> tuple[dict, bool]:
    """(schema, always written) of one field."""
    if (owner, name) in ELIDED:
        sch, _ = _field_schema(t, "", name)
        return {**sch, "description": ELIDED[(owner, name)]}, False
    if isinstance(t, mi.UnionType):
        inner = [u for u in t.types if not isinstance(u, mi.NoneType)]
        if len(inner) != 1:
            raise TypeError(f"{owner}.{name}: only X | None unions have a JSON form")
        sch, _ = _field_schema(inner[0], owner, name)
        return {**sch, "description": "left out when unset"}, False
    if isinstance(t, mi.FloatType):
        return {"type": "number", "description": "left out when not finite"}, False
    if isinstance(t, mi.CustomType) and t.cls is np.ndarray:
        return _array_schema(ARRAY_LAYOUT.get((owner, name), "packed")), True
    return _value_schema(t, owner, name), True


def _value_schema(t: mi.Type, owner: str, name: str) -> dict:
    if isinstance(t, mi.BoolType):
        return {"type": "boolean"}
    if isinstance(t, mi.IntType):
        return {"type": "integer"}
    if isinstance(t, mi.FloatType):
        return {"type": "number"}
    if isinstance(t, mi.StrType):
        return {"type": "string"}
    if isinstance(t, mi.BytesType):
        return {"type": "string", "contentEncoding": "base64"}
    if isinstance(t, mi.LiteralType):
        kinds = {type(v) for v in t.values}
        return {"type": "string" if kinds == {str} else "integer", "enum": list(t.values)}
    if isinstance(t, mi.StructType):
        return _struct_schema(t, t.cls.__name__)
    if isinstance(t, mi.ListType):
        item = _value_schema(t.item_type, owner, name)
        if item.get("type") == "array":
            raise TypeError(f"{owner}.{name}: Foxglove reads no arrays of arrays")
        if item.get("contentEncoding"):
            raise TypeError(f"{owner}.{name}: Foxglove reads no arrays of base64 strings")
        if isinstance(t.item_type, mi.FloatType):
            item = {"type": "number", "description": "non-finite values are written as 0"}
        return {"type": "array", "items": item}
    if isinstance(t, mi.DictType):
        return {
            "type": "object",
            "properties": {},
            "additionalProperties": _value_schema(t.value_type, owner, name),
        }
    raise TypeError(f"{owner}.{name}: no JSON form for {type(t).__name__}")


def _array_schema(layout: str | tuple[str, ...]) -> dict:
    if layout == "list":
        return {
            "type": "array",
            "items": {"type": "number"},
            "description": f"rounded to {LIST_DECIMALS} decimals; "
            "non-finite values (no return) are written as 0",
        }
    if isinstance(layout, tuple):
        cols = {c: {"type": "number"} for c in layout}
        return {
            "type": "array",
            "items": {"type": "object", "properties": cols, "required": list(layout)},
        }
    return {
        "type": "object",
        "description": "numpy array: raw little-endian bytes (base64) with dtype and shape",
        "properties": {
            "dtype": {"type": "string"},
            "shape": {"type": "array", "items": {"type": "integer"}},
            "data": {"type": "string", "contentEncoding": "base64"},
        },
        "required": ["dtype", "shape", "data"],
    }


# -- encoding -----------------------------------------------------------------------------------
_json = msgspec.json.Encoder()


def to_json(msg: Message) -> bytes:
    """The JSON bytes of ``msg`` as its ``json_schema`` describes them."""
    fast = _fast_encoder(type(msg))
    if fast is not None:
        out = fast(msg)
        if b"null" not in out:  # no NaN or infinity written as null (nor "null" in a string)
            return out
    return _json.encode(to_jsonable(msg))


def to_jsonable(msg: Message) -> dict:
    return _struct_encoder(type(msg))(msg)


@cache
def _fast_encoder(cls: type) -> Callable[[Any], bytes] | None:
    """msgspec's own JSON encoder, with the type's one array field laid out by ``ARRAY_LAYOUT``;
    None for a type with more than one array. msgspec writes an unset optional, NaN and infinity
    as ``null``: the caller then falls back to the exact encoder."""
    info = mi.type_info(cls)
    arrays = [
        f for f in info.fields if isinstance(f.type, mi.CustomType) and f.type.cls is np.ndarray
    ]
    if len(arrays) > 1 or not all(_plain(f.type) or f in arrays for f in info.fields):
        return None
    if any((cls.type_name(), f.name) in ELIDED for f in info.fields):
        return None
    layout = ARRAY_LAYOUT.get((cls.type_name(), arrays[0].name), "packed") if arrays else "packed"
    array = _array_encoder(layout)

    def hook(obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return array(obj)
        raise NotImplementedError(type(obj).__name__)

    enc = msgspec.json.Encoder(enc_hook=hook)
    return enc.encode


def _plain(t: mi.Type) -> bool:
    """A type msgspec writes to JSON as ``_encoder`` does, but for ``null``s (no arrays; an
    optional only of such a type)."""
    if isinstance(t, mi.UnionType):
        return all(_plain(u) for u in t.types)
    if isinstance(t, mi.CustomType):
        return False
    if isinstance(t, mi.StructType):
        return all(_plain(f.type) for f in t.fields)
    if isinstance(t, mi.ListType):
        return _plain(t.item_type)
    if isinstance(t, mi.DictType):
        return _plain(t.value_type)
    return True


@cache
def _struct_encoder(cls: type) -> Encoder:
    info = mi.type_info(cls)
    owner = cls.type_name() if issubclass(cls, Message) else cls.__name__
    tag = (info.tag_field, info.tag) if info.tag_field else None
    fields = [
        (f.name, f.encode_name, _encoder(f.type, owner, f.name))
        for f in _ordered(info.fields)
        if (owner, f.name) not in ELIDED
    ]

    def encode(obj: Any) -> dict:
        out: dict[str, Any] = {tag[0]: tag[1]} if tag else {}
        for attr, key, enc in fields:
            v = enc(getattr(obj, attr))
            if v is not _OMIT:
                out[key] = v
        return out

    return encode


def _encoder(t: mi.Type, owner: str, name: str) -> Encoder:
    if isinstance(t, mi.UnionType):
        inner = _encoder(next(u for u in t.types if not isinstance(u, mi.NoneType)), owner, name)
        return lambda v: _OMIT if v is None else inner(v)
    if isinstance(t, mi.FloatType):
        return lambda v: v if math.isfinite(v) else _OMIT
    if isinstance(t, mi.BytesType):
        return lambda v: base64.b64encode(v).decode("ascii")
    if isinstance(t, mi.StructType):
        return _struct_encoder(t.cls)
    if isinstance(t, mi.ListType):
        if isinstance(t.item_type, mi.FloatType):
            return lambda v: [x if math.isfinite(x) else 0.0 for x in v]
        if isinstance(t.item_type, (mi.StrType, mi.IntType, mi.BoolType, mi.LiteralType)):
            return list
        item = _encoder(t.item_type, owner, name)
        return lambda v: [item(x) for x in v]
    if isinstance(t, mi.DictType):
        val = _encoder(t.value_type, owner, name)
        return lambda v: {
            k: x for k, x in ((str(k), val(y)) for k, y in v.items()) if x is not _OMIT
        }
    if isinstance(t, mi.CustomType) and t.cls is np.ndarray:
        return _array_encoder(ARRAY_LAYOUT.get((owner, name), "packed"))
    return lambda v: v


def _array_encoder(layout: str | tuple[str, ...]) -> Encoder:
    if layout == "list":

        def as_list(a: np.ndarray) -> list:
            a = np.asarray(a, float).ravel()
            return np.round(np.where(np.isfinite(a), a, 0.0), LIST_DECIMALS).tolist()

        return as_list
    if isinstance(layout, tuple):

        def as_rows(a: np.ndarray) -> list[dict]:
            k = len(layout)
            a = np.asarray(a, float).ravel()
            a = a[: a.size // k * k].reshape(-1, k)  # a malformed shape keeps its whole rows
            return [
                dict(zip(layout, row, strict=True))
                for row in np.where(np.isfinite(a), a, 0.0).tolist()
            ]

        return as_rows

    def packed(a: np.ndarray) -> dict:
        a = np.ascontiguousarray(a)
        if a.dtype.byteorder == ">":
            a = a.astype(a.dtype.newbyteorder("<"))
        dt = a.dtype.str.replace("=", "<" if np.little_endian else ">")
        return {
            "dtype": dt,
            "shape": list(a.shape),
            "data": base64.b64encode(a.tobytes()).decode("ascii"),
        }

    return packed
