"""Darknet in torch: parse a ``.cfg``, build the network, load and save ``.weights``.

Covers what YOLOv3-tiny uses (Redmon & Farhadi 2018, "YOLOv3: An Incremental Improvement";
the file formats are darknet's ``parser.c``): ``[convolutional]`` (batch_normalize, leaky or
linear), ``[maxpool]`` (including the size-2 stride-1 pool, padded on the right/bottom as darknet
does), ``[route]``, ``[upsample]``, ``[shortcut]`` and ``[yolo]``. Batch norm is folded into the
convolution at load time (inference only).

Weights file: int32 major, minor, revision; ``seen`` as int64 when major*10+minor >= 2 (else
int32); then per convolutional layer in order: biases (or, with batch norm, bn biases, scales,
rolling means, rolling variances), then the conv weights [out, in, k, k], all float32.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

BN_EPS = 1e-6  # as darknet (normalize_cpu: sqrt(var) + .000001f) and OpenCV's importer use


class DarknetError(ValueError):
    """A malformed .cfg or .weights file; the message names the file and the section."""


@dataclass
class Section:
    kind: str
    options: dict[str, str] = field(default_factory=dict)
    line: int = 0

    def int(self, key: str, default: int | None = None) -> int:
        return int(self._get(key, default))

    def float(self, key: str, default: float | None = None) -> float:
        return float(self._get(key, default))

    def ints(self, key: str) -> list[int]:
        return [int(v) for v in self._get(key, None).split(",") if v.strip()]

    def _get(self, key: str, default: object) -> str:
        if key in self.options:
            return self.options[key]
        if default is None:
            raise DarknetError(f"[{self.kind}] at line {self.line} lacks '{key}'")
        return str(default)


def parse_cfg(text: str, name: str = "<cfg>") -> list[Section]:
    """Sections of a darknet cfg in order (the first is ``[net]``)."""
    sections: list[Section] = []
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("["):
            if not line.endswith("]"):
                raise DarknetError(f"{name}:{i}: bad section header {raw!r}")
            sections.append(Section(line[1:-1].strip(), {}, i))
        elif "=" in line:
            if not sections:
                raise DarknetError(f"{name}:{i}: option before any section")
            k, v = line.split("=", 1)
            sections[-1].options[k.strip()] = v.strip()
        else:
            raise DarknetError(f"{name}:{i}: cannot parse {raw!r}")
    if not sections or sections[0].kind not in ("net", "network"):
        raise DarknetError(f"{name}: the first section must be [net]")
    return sections


@dataclass
class YoloHead:
    """One ``[yolo]`` layer: its anchors in input pixels and class count."""

    anchors: list[tuple[float, float]]
    classes: int


class Darknet(nn.Module):
    """The network of a cfg. ``forward(x)`` returns the raw outputs of each ``[yolo]`` layer."""

    def __init__(self, sections: list[Section]) -> None:
        super().__init__()
        net = sections[0]
        self.width = net.int("width", 416)
        self.height = net.int("height", 416)
        self.channels = net.int("channels", 3)
        self.defs = sections[1:]
        self.convs = nn.ModuleDict()
        self.bn: dict[int, bool] = {}
        self.heads: dict[int, YoloHead] = {}
        ch, out_ch = self.channels, []
        for i, s in enumerate(self.defs):
            if s.kind == "convolutional":
                filters, size = s.int("filters"), s.int("size")
                stride, pad = s.int("stride", 1), s.int("pad", 0)
                if s.options.get("activation", "linear") not in ("leaky", "linear"):
                    raise DarknetError(
                        f"[convolutional] at line {s.line}: activation "
                        f"{s.options['activation']!r} not supported"
                    )
                self.bn[i] = bool(s.int("batch_normalize", 0))
                self.convs[str(i)] = nn.Conv2d(
                    ch, filters, size, stride, size // 2 if pad else 0, bias=True
                )
                ch = filters
            elif s.kind == "maxpool":
                pass
            elif s.kind == "upsample":
                pass
            elif s.kind == "route":
                layers = [v if v >= 0 else i + v for v in s.ints("layers")]
                if any(v < 0 or v >= i for v in layers):
                    raise DarknetError(
                        f"[route] at line {s.line}: layers {s.options['layers']} out of range"
                    )
                s.options["_abs"] = ",".join(map(str, layers))
                ch = sum(out_ch[v] for v in layers)
            elif s.kind == "shortcut":
                pass
            elif s.kind == "yolo":
                mask = s.ints("mask")
                a = s.ints("anchors") if "anchors" in s.options else []
                pairs = [(float(a[2 * k]), float(a[2 * k + 1])) for k in range(len(a) // 2)]
                self.heads[i] = YoloHead([pairs[m] for m in mask], s.int("classes", 80))
                if ch != len(mask) * (5 + self.heads[i].classes):
                    raise DarknetError(
                        f"[yolo] at line {s.line}: input has {ch} channels, "
                        f"needs {len(mask)}*(5+classes)"
                    )
            else:
                raise DarknetError(f"[{s.kind}] at line {s.line}: layer type not supported")
            out_ch.append(ch)

    @classmethod
    def from_cfg(cls, path: str | Path) -> Darknet:
        path = Path(path)
        return cls(parse_cfg(path.read_text(), str(path)))

    def conv_layers(self) -> list[int]:
        return [i for i, s in enumerate(self.defs) if s.kind == "convolutional"]

    def forward(self, x: torch.Tensor) -> list[tuple[int, torch.Tensor]]:
        outs: list[torch.Tensor] = []
        heads: list[tuple[int, torch.Tensor]] = []
        for i, s in enumerate(self.defs):
            if s.kind == "convolutional":
                x = self.convs[str(i)](x)
                if s.options.get("activation") == "leaky":
                    x = F.leaky_relu(x, 0.1)
            elif s.kind == "maxpool":
                size, stride = s.int("size"), s.int("stride", 1)
                x = _darknet_maxpool(x, size, stride, s.int("padding", size - 1))
            elif s.kind == "upsample":
                x = F.interpolate(x, scale_factor=s.int("stride", 2), mode="nearest")
            elif s.kind == "route":
                parts = [outs[int(v)] for v in s.options["_abs"].split(",")]
                x = parts[0] if len(parts) == 1 else torch.cat(parts, 1)
            elif s.kind == "shortcut":
                x = x + outs[s.int("from") + i if s.int("from") < 0 else s.int("from")]
            elif s.kind == "yolo":
                heads.append((i, x))
            outs.append(x)
        return heads

    # -- weights -----------------------------------------------------------------------------------
    def load_weights(self, path: str | Path) -> tuple[int, int, int, int]:
        """Load a darknet ``.weights`` file (batch norm folded in); returns (major, minor, revision,
        seen)."""
        path = Path(path)
        data = path.read_bytes()
        if len(data) < 16:
            raise DarknetError(f"{path}: too short for a darknet weights header")
        major, minor, revision = np.frombuffer(data, np.int32, 3)
        wide = major * 10 + minor >= 2
        seen = int(np.frombuffer(data, np.int64 if wide else np.int32, 1, 12)[0])
        off = 12 + (8 if wide else 4)
        body = np.frombuffer(data, np.float32, (len(data) - off) // 4, off)
        pos = 0

        def take(n: int, what: str, i: int) -> np.ndarray:
            nonlocal pos
            if pos + n > len(body):
                raise DarknetError(
                    f"{path}: ends inside {what} of layer {i} (file too short for this cfg)"
                )
            out = body[pos : pos + n]
            pos += n
            return out

        with torch.no_grad():
            for i in self.conv_layers():
                conv = self.convs[str(i)]
                n_out, n_w = conv.out_channels, conv.weight.numel()
                if self.bn[i]:
                    beta, gamma, mean, var = (
                        take(n_out, w, i)
                        for w in ("bn biases", "bn scales", "bn means", "bn variances")
                    )
                    w = take(n_w, "conv weights", i).reshape(conv.weight.shape)
                    scale = gamma / np.sqrt(var + BN_EPS)
                    conv.weight.copy_(torch.from_numpy(w * scale[:, None, None, None]))
                    conv.bias.copy_(torch.from_numpy(beta - mean * scale))
                else:
                    b = take(n_out, "conv biases", i)
                    w = take(n_w, "conv weights", i).reshape(conv.weight.shape)
                    conv.bias.copy_(torch.from_numpy(b.copy()))
                    conv.weight.copy_(torch.from_numpy(w.copy()))
        if pos != len(body):
            raise DarknetError(
                f"{path}: {len(body) - pos} float32 values left over "
                "(weights do not match this cfg)"
            )
        return int(major), int(minor), int(revision), seen

    def expected_weight_count(self) -> int:
        n = 0
        for i in self.conv_layers():
            conv = self.convs[str(i)]
            n += conv.weight.numel() + conv.out_channels * (4 if self.bn[i] else 1)
        return n


def _darknet_maxpool(x: torch.Tensor, size: int, stride: int, padding: int) -> torch.Tensor:
    """darknet's maxpool: out = (w + padding - size) // stride + 1, window offset -padding // 2,
    cells outside the input ignored. Pads (with -inf) only what the last window really reaches,
    so the usual even-sized stride-2 pool needs no copy."""
    left = padding // 2
    h, w = x.shape[-2:]
    oh, ow = (h + padding - size) // stride + 1, (w + padding - size) // stride + 1
    right_w = max(0, (ow - 1) * stride + size - w - left)
    right_h = max(0, (oh - 1) * stride + size - h - left)
    if left or right_w or right_h:
        x = F.pad(x, (left, right_w, left, right_h), value=float("-inf"))
    return F.max_pool2d(x, size, stride)


def write_weights(
    path: str | Path,
    net: Darknet,
    rng: np.random.Generator,
    header: tuple[int, int, int, int] = (0, 2, 0, 32013312),
) -> dict[int, dict[str, np.ndarray]]:
    """Write a random darknet weights file for ``net``'s cfg; returns the raw arrays per layer.

    Used to test the parser: what is written must come back (batch norm folded) exactly.
    """
    major, minor, revision, seen = header
    chunks = [np.array([major, minor, revision], np.int32).tobytes()]
    chunks.append(np.array([seen], np.int64 if major * 10 + minor >= 2 else np.int32).tobytes())
    raw: dict[int, dict[str, np.ndarray]] = {}
    for i in net.conv_layers():
        conv = net.convs[str(i)]
        n_out = conv.out_channels
        layer: dict[str, np.ndarray] = {}
        if net.bn[i]:
            layer["beta"] = rng.normal(0, 0.1, n_out).astype(np.float32)
            layer["gamma"] = rng.uniform(0.5, 1.5, n_out).astype(np.float32)
            layer["mean"] = rng.normal(0, 0.1, n_out).astype(np.float32)
            layer["var"] = rng.uniform(0.5, 2.0, n_out).astype(np.float32)
            order = ("beta", "gamma", "mean", "var")
        else:
            layer["bias"] = rng.normal(0, 0.1, n_out).astype(np.float32)
            order = ("bias",)
        fan_in = conv.weight[0].numel()
        layer["weight"] = rng.normal(0, 1 / np.sqrt(fan_in), tuple(conv.weight.shape)).astype(
            np.float32
        )
        chunks.extend(layer[k].tobytes() for k in (*order, "weight"))
        raw[i] = layer
    Path(path).write_bytes(b"".join(chunks))
    return raw
