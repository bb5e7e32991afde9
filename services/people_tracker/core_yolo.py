"""Camera person detector: YOLOv3-tiny (Redmon & Farhadi 2018) in torch, and boxes to 3D points.

Pipeline: letterbox the RGB image to the network size (aspect kept, grey 0.5 padding, as
darknet's ``letterbox_image``), run ``Darknet``, decode each ``[yolo]`` head
(x = (col + sigmoid(tx)) / W, w = exp(tw) * anchor_w / net_w, score = sigmoid(obj) *
sigmoid(class)), non-maximum suppression per class, then undo the letterbox. A person box
becomes a 3D point from the depth image: the robust median of the box's core (centre of the
torso, where the background rarely shows), back-projected through the pinhole intrinsics and
moved into the robot base frame by the camera mount.

The model loads from a folder (``models/yolov3-tiny`` by default, fetched by ``make setup``);
nothing is downloaded here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from services.people_tracker.darknet import Darknet
from services.people_tracker.weights import FILES, WeightsError

PERSON_CLASS = 0


@dataclass(frozen=True)
class Box:
    """A detection in image pixels: corners, score and COCO class id."""

    x0: float
    y0: float
    x1: float
    y1: float
    score: float
    cls: int


@dataclass(frozen=True)
class PersonPoint:
    """A person seen by the camera, in the robot base frame [m], with its depth and height [m]."""

    x: float
    y: float
    depth_m: float
    height_m: float
    score: float
    box: Box


def letterbox(rgb: np.ndarray, size: int) -> tuple[np.ndarray, float, int, int]:
    """(size, size, 3) float32 in [0, 1], scale, pad_x, pad_y (darknet's letterbox, bilinear)."""
    import cv2

    h, w = rgb.shape[:2]
    scale = min(size / w, size / h)
    nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
    resized = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    out = np.full((size, size, 3), 0.5, np.float32)
    px, py = (size - nw) // 2, (size - nh) // 2
    out[py : py + nh, px : px + nw] = resized.astype(np.float32) / 255.0
    return out, scale, px, py


def decode_heads(net: Darknet, heads: list[tuple[int, torch.Tensor]]) -> np.ndarray:
    """Rows [x, y, w, h (fractions of the input), objectness, class scores...] as OpenCV's region
    layer.

    Row order is (head, grid row, grid column, anchor), so it lines up with ``cv2.dnn`` output.
    Class scores are objectness * sigmoid(class logit).
    """
    rows = []
    for i, out in heads:
        head = net.heads[i]
        b, _, gh, gw = out.shape
        na, nc = len(head.anchors), head.classes
        p = out.view(b, na, 5 + nc, gh, gw).permute(0, 3, 4, 1, 2)[0]  # (gh, gw, na, 5+nc)
        gy, gx = torch.meshgrid(torch.arange(gh), torch.arange(gw), indexing="ij")
        anchors = torch.tensor(head.anchors, dtype=out.dtype)
        x = (gx[..., None] + torch.sigmoid(p[..., 0])) / gw
        y = (gy[..., None] + torch.sigmoid(p[..., 1])) / gh
        w = torch.exp(p[..., 2]) * anchors[:, 0] / net.width
        h = torch.exp(p[..., 3]) * anchors[:, 1] / net.height
        obj = torch.sigmoid(p[..., 4])
        cls = torch.sigmoid(p[..., 5:]) * obj[..., None]
        rows.append(torch.cat([torch.stack([x, y, w, h, obj], -1), cls], -1).reshape(-1, 5 + nc))
    return torch.cat(rows).numpy()


def nms(
    boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, containment: float = 0.8
) -> list[int]:
    """Greedy non-maximum suppression; ``boxes`` (N, 4) as x0, y0, x1, y1. Returns kept indices.

    Besides IoU, a box lying mostly (``containment`` of its area) inside a better one is
    suppressed: YOLO often adds a torso-only box inside a whole-person box.
    """
    order = np.argsort(-scores)
    keep: list[int] = []
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    while len(order):
        i = order[0]
        keep.append(int(i))
        rest = order[1:]
        ix0 = np.maximum(boxes[i, 0], boxes[rest, 0])
        iy0 = np.maximum(boxes[i, 1], boxes[rest, 1])
        ix1 = np.minimum(boxes[i, 2], boxes[rest, 2])
        iy1 = np.minimum(boxes[i, 3], boxes[rest, 3])
        inter = np.clip(ix1 - ix0, 0, None) * np.clip(iy1 - iy0, 0, None)
        iou = inter / (area[i] + area[rest] - inter + 1e-9)
        inside = inter / (np.minimum(area[i], area[rest]) + 1e-9)
        order = rest[(iou <= iou_threshold) & (inside <= containment)]
    return keep


class YoloDetector:
    """YOLOv3-tiny on RGB images at a fixed square input size (320 or 416)."""

    def __init__(
        self,
        model_dir: str | Path,
        input_size: int = 416,
        score_threshold: float = 0.3,
        nms_iou: float = 0.45,
        threads: int = 2,
    ) -> None:
        model_dir = Path(model_dir)
        missing = [n for n in FILES if not (model_dir / n).is_file()]
        if missing:
            raise WeightsError(
                f"YOLOv3-tiny files missing in {model_dir} ({', '.join(missing)}); run `make setup`"
            )
        if input_size % 32:
            raise ValueError(f"input_size must be a multiple of 32, got {input_size}")
        torch.set_num_threads(threads)
        self.net = Darknet.from_cfg(model_dir / "yolov3-tiny.cfg").eval()
        self.net.load_weights(model_dir / "yolov3-tiny.weights")
        self.net.width = self.net.height = input_size
        self.names = (model_dir / "coco.names").read_text().split("\n")
        self.input_size = input_size
        self.score_threshold = score_threshold
        self.nms_iou = nms_iou

    def raw(self, blob: np.ndarray) -> np.ndarray:
        """Decoded rows for a (size, size, 3) float image in [0, 1] (RGB)."""
        x = torch.from_numpy(np.ascontiguousarray(blob.transpose(2, 0, 1)))[None]
        with torch.inference_mode():
            return decode_heads(self.net, self.net(x))

    def detect(self, rgb: np.ndarray, classes: tuple[int, ...] = (PERSON_CLASS,)) -> list[Box]:
        """Boxes (in the original image's pixels) of the given classes, after NMS."""
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected an (H, W, 3) RGB image, got shape {rgb.shape}")
        blob, scale, px, py = letterbox(rgb, self.input_size)
        rows = self.raw(blob)
        s = self.input_size
        out: list[Box] = []
        for c in classes:
            sc = rows[:, 5 + c]
            sel = np.nonzero(sc >= self.score_threshold)[0]
            if not len(sel):
                continue
            r = rows[sel]
            xyxy = np.stack(
                [
                    (r[:, 0] - r[:, 2] / 2) * s,
                    (r[:, 1] - r[:, 3] / 2) * s,
                    (r[:, 0] + r[:, 2] / 2) * s,
                    (r[:, 1] + r[:, 3] / 2) * s,
                ],
                1,
            )
            xyxy[:, [0, 2]] = (xyxy[:, [0, 2]] - px) / scale
            xyxy[:, [1, 3]] = (xyxy[:, [1, 3]] - py) / scale
            xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0, rgb.shape[1])
            xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0, rgb.shape[0])
            for k in nms(xyxy, sc[sel], self.nms_iou):
                out.append(Box(*map(float, xyxy[k]), float(sc[sel][k]), c))
        return out


def box_depth_m(
    depth_mm: np.ndarray, box: Box, core_fraction: float = 0.4, band_m: float = 0.4
) -> float | None:
    """Robust depth of a box [m]: median of the core's valid pixels, refined within ``band_m`` of it
    around the nearest well-populated mode (so background between the legs does not pull it)."""
    h, w = depth_mm.shape
    bw, bh = box.x1 - box.x0, box.y1 - box.y0
    cx, cy = (box.x0 + box.x1) / 2, box.y0 + 0.4 * bh  # torso centre: a bit above mid-height
    u0, u1 = (
        int(max(0, cx - core_fraction * bw / 2)),
        int(min(w, math.ceil(cx + core_fraction * bw / 2))),
    )
    v0, v1 = (
        int(max(0, cy - core_fraction * bh / 2)),
        int(min(h, math.ceil(cy + core_fraction * bh / 2))),
    )
    core = depth_mm[v0:v1, u0:u1]
    d = core[core > 0].astype(np.float64) / 1000.0
    if d.size < 4:
        return None
    # The person is the nearest dense cluster: start from the 30th percentile, refine by medians.
    m = float(np.percentile(d, 30))
    for _ in range(3):
        near = d[np.abs(d - m) < band_m]
        if near.size < 3:
            break
        m = float(np.median(near))
    return m


def box_to_point(
    box: Box,
    depth_mm: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    mount: tuple[float, float, float],
    mount_height_m: float,
    core_fraction: float = 0.4,
    body_offset_m: float = 0.12,
) -> PersonPoint | None:
    """Back-project a person box to the base frame. Depth is along the optical axis (z-depth).

    The depth is of the body's visible surface; the person's centre lies ``body_offset_m``
    (about half a torso depth) farther along the viewing ray.

    Optical frame: z forward, x right, y down; the mount's +x is the optical axis, so the point
    is (z, -x) in the camera's planar frame, then rotated and shifted by ``mount`` (x, y, yaw).
    """
    z = box_depth_m(depth_mm, box, core_fraction)
    if z is None or fx <= 0 or fy <= 0:
        return None
    u = (box.x0 + box.x1) / 2
    xo = (u - cx) * z / fx
    v_top = box.y0
    height = mount_height_m - (v_top - cy) * z / fy
    mx, my, myaw = mount
    c, s = math.cos(myaw), math.sin(myaw)
    fwd, left = z, -xo
    ray = math.hypot(fwd, left)
    fwd, left = fwd * (1 + body_offset_m / ray), left * (1 + body_offset_m / ray)
    return PersonPoint(mx + c * fwd - s * left, my + s * fwd + c * left, z, height, box.score, box)


def frame_points(
    detector: YoloDetector, frame, core_fraction: float = 0.4, body_offset_m: float = 0.12
) -> tuple[list[PersonPoint], float]:
    """People (base frame) in an ``RGBDFrame`` and the camera's half horizontal field of view [rad].

    Raises ValueError naming the problem for a frame that cannot be used (bad JPEG, size mismatch,
    bad intrinsics).
    """
    import cv2

    bgr = (
        cv2.imdecode(np.frombuffer(frame.rgb_jpeg, np.uint8), cv2.IMREAD_COLOR)
        if frame.rgb_jpeg
        else None
    )
    if bgr is None:
        raise ValueError("RGBDFrame: rgb_jpeg is not a decodable JPEG")
    depth = np.asarray(frame.depth_mm)
    if depth.shape != bgr.shape[:2]:
        raise ValueError(
            f"RGBDFrame: depth {depth.shape} and colour {bgr.shape[:2]} differ in size"
        )
    if not (frame.fx > 0 and frame.fy > 0):
        raise ValueError("RGBDFrame: intrinsics fx, fy must be positive")
    boxes = detector.detect(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    mount = frame.mount.as_tuple()
    pts = []
    for b in boxes:
        p = box_to_point(
            b,
            depth,
            frame.fx,
            frame.fy,
            frame.cx,
            frame.cy,
            mount,
            frame.mount_height_m,
            core_fraction,
            body_offset_m,
        )
        if p is not None:
            pts.append(p)
    half_fov = math.atan2(max(frame.cx, frame.width - frame.cx), frame.fx)
    return pts, half_fov
