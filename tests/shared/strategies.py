"""Hypothesis strategies for every message type, built from the Struct fields' annotations."""

from __future__ import annotations

import types
import typing

import msgspec
import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

ARRAY_DTYPES = [
    np.float32,
    np.float64,
    np.int8,
    np.uint8,
    np.int16,
    np.uint16,
    np.int32,
    np.int64,
    np.bool_,
]

arrays = st.sampled_from(ARRAY_DTYPES).flatmap(
    lambda dt: hnp.arrays(dt, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6))
)
floats = st.floats(allow_nan=True, allow_infinity=True)
ints = st.integers(-(2**63), 2**63 - 1)
texts = st.text(max_size=12)


def for_type(tp: object) -> st.SearchStrategy:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is np.ndarray:
        return arrays
    if tp is float:
        return floats
    if tp is bool:
        return st.booleans()
    if tp is int:
        return ints
    if tp is str:
        return texts
    if tp is bytes:
        return st.binary(max_size=64)
    if origin is typing.Literal:
        return st.sampled_from(args)
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*[for_type(a) for a in args])
    if tp is type(None):
        return st.none()
    if origin is list:
        return st.lists(for_type(args[0]), max_size=4)
    if origin is dict:
        return st.dictionaries(for_type(args[0]), for_type(args[1]), max_size=4)
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return struct(tp)
    raise NotImplementedError(f"no strategy for {tp!r}")


def struct(cls: type) -> st.SearchStrategy:
    hints = typing.get_type_hints(cls)
    fields = {f: for_type(hints[f]) for f in cls.__struct_fields__}
    return st.fixed_dictionaries(fields).map(lambda kw: cls(**kw))
