"""What Foxglove's readers accept, restated for tests.

- ``foxglove_json_schema_problems``: the rules of ``parseJsonSchema`` in foxglove/mcap
  (typescript/support), which Foxglove runs on every ``jsonschema`` channel and which throws on
  anything else: object root with properties; one type per field among boolean, string
  (contentEncoding absent or base64), number, integer, object, array; array items boolean,
  string without contentEncoding, number, integer or object; ``oneOf`` only of numeric consts.
- ``decode_mcap``: every message of an MCAP, decoded with its declared schema (protobuf through
  mcap-protobuf-support from the file's FileDescriptorSet; json parsed and validated against its
  JSON schema).
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

_SCALARS = {"boolean", "number", "integer"}


def foxglove_json_schema_problems(schema: dict, path: str = "$") -> list[str]:
    if schema.get("type") != "object":
        return [f"{path}: type must be 'object', is {schema.get('type')!r}"]
    props = schema.get("properties")
    if not isinstance(props, dict):
        return [f"{path}: an object needs 'properties'"]
    out: list[str] = []
    for name, fs in props.items():
        p = f"{path}.{name}"
        if "oneOf" in fs:
            if not all(isinstance(a.get("const"), (int, float)) for a in fs["oneOf"]):
                out.append(f"{p}: oneOf alternatives must be numeric consts")
            continue
        t = fs.get("type")
        if t in _SCALARS:
            continue
        if t == "string":
            if fs.get("contentEncoding") not in (None, "base64"):
                out.append(f"{p}: contentEncoding {fs['contentEncoding']!r}")
        elif t == "object":
            out += foxglove_json_schema_problems(fs, p)
        elif t == "array":
            item = fs.get("items") or {}
            it = item.get("type")
            if it == "object":
                out += foxglove_json_schema_problems(item, p + "[]")
            elif it == "string" and item.get("contentEncoding") is not None:
                out.append(f"{p}[]: array items may not have a contentEncoding")
            elif it not in _SCALARS | {"string"}:
                out.append(f"{p}[]: unsupported item type {it!r}")
        else:
            out.append(f"{p}: unsupported type {t!r}")
    return out


@dataclass
class Decoded:
    """Per topic: schema name, schema encoding, message encoding, decoded messages, log times."""

    schema: dict[str, str] = field(default_factory=dict)
    schema_encoding: dict[str, str] = field(default_factory=dict)
    encoding: dict[str, str] = field(default_factory=dict)
    schema_data: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list] = field(default_factory=lambda: defaultdict(list))
    log_times: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))


def decode_mcap(path: Path) -> Decoded:
    """Every message decoded with its channel's schema; raises on the first that does not."""
    out = Decoded()
    pb = DecoderFactory()
    decoders: dict[int, object] = {}
    validators: dict[int, jsonschema.Validator] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            topic = channel.topic
            out.schema[topic] = schema.name if schema else ""
            out.schema_encoding[topic] = schema.encoding if schema else ""
            out.encoding[topic] = channel.message_encoding
            out.schema_data[topic] = schema.data if schema else b""
            if channel.message_encoding == "protobuf":
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = decoders[channel.id] = pb.decoder_for("protobuf", schema)
                out.messages[topic].append(dec(message.data))
            elif channel.message_encoding == "json":
                v = validators.get(channel.id)
                if v is None:
                    sch = json.loads(schema.data)
                    problems = foxglove_json_schema_problems(sch)
                    assert not problems, f"{topic}: Foxglove would reject its schema: {problems}"
                    v = validators[channel.id] = jsonschema.Draft202012Validator(sch)
                obj = json.loads(message.data)
                v.validate(obj)
                out.messages[topic].append(obj)
            else:
                raise AssertionError(
                    f"{topic}: message encoding {channel.message_encoding!r} Foxglove cannot read"
                )
            out.log_times[topic].append(message.log_time)
    return out
