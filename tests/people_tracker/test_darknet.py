"""Darknet cfg/weights parser: round trip with a random weights file, errors, and the
cross-check against OpenCV's own darknet importer (``cv2.dnn.readNetFromDarknet``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from services.people_tracker.core_yolo import YoloDetector, decode_heads, letterbox
from services.people_tracker.darknet import BN_EPS, Darknet, DarknetError, parse_cfg, write_weights
from services.people_tracker.weights import DEFAULT_DIR, WeightsError, check

TOL = 1e-3
CV_CLASS_THRESHOLD = 0.2  # OpenCV's region layer zeroes class scores below this

# A small cfg with every layer kind YOLOv3-tiny uses (incl. the size-2 stride-1 maxpool).
SMALL_CFG = """
[net]
width=64
height=64
channels=3
[convolutional]
batch_normalize=1
filters=8
size=3
stride=1
pad=1
activation=leaky
[maxpool]
size=2
stride=2
[convolutional]
batch_normalize=1
filters=16
size=3
stride=1
pad=1
activation=leaky
[maxpool]
size=2
stride=1
[convolutional]
size=1
stride=1
pad=1
filters=21
activation=linear
[yolo]
mask = 0,1,2
anchors = 10,14,  23,27,  37,58
classes=2
num=3
[route]
layers = -3
[upsample]
stride=2
[route]
layers = -1, 0
[convolutional]
size=1
stride=1
pad=1
filters=21
activation=linear
[yolo]
mask = 0,1,2
anchors = 10,14,  23,27,  37,58
classes=2
num=3
"""


def small_net(tmp_path: Path, seed: int = 0) -> tuple[Path, Path, dict]:
    cfg = tmp_path / "small.cfg"
    cfg.write_text(SMALL_CFG)
    net = Darknet.from_cfg(cfg)
    raw = write_weights(tmp_path / "small.weights", net, np.random.default_rng(seed))
    return cfg, tmp_path / "small.weights", raw


def test_round_trip_random_weights(tmp_path):
    cfg, wpath, raw = small_net(tmp_path)
    net = Darknet.from_cfg(cfg)
    header = net.load_weights(wpath)
    assert header == (0, 2, 0, 32013312)
    assert wpath.stat().st_size == 20 + 4 * net.expected_weight_count()
    for i, layer in raw.items():
        conv = net.convs[str(i)]
        if "gamma" in layer:
            scale = layer["gamma"] / np.sqrt(layer["var"] + BN_EPS)
            np.testing.assert_allclose(
                conv.weight.detach().numpy(),
                layer["weight"] * scale[:, None, None, None],
                rtol=1e-6,
            )
            np.testing.assert_allclose(
                conv.bias.detach().numpy(),
                layer["beta"] - layer["mean"] * scale,
                rtol=1e-5,
                atol=1e-7,
            )
        else:
            np.testing.assert_array_equal(conv.weight.detach().numpy(), layer["weight"])
            np.testing.assert_array_equal(conv.bias.detach().numpy(), layer["bias"])
    heads = net(torch.zeros(1, 3, 64, 64))
    assert [tuple(h.shape) for _, h in heads] == [(1, 21, 32, 32), (1, 21, 64, 64)]


def test_truncated_or_oversized_weights_rejected(tmp_path):
    cfg, wpath, _ = small_net(tmp_path)
    data = wpath.read_bytes()
    (tmp_path / "short.weights").write_bytes(data[:-8])
    (tmp_path / "long.weights").write_bytes(data + b"\0" * 8)
    with pytest.raises(DarknetError, match="ends inside"):
        Darknet.from_cfg(cfg).load_weights(tmp_path / "short.weights")
    with pytest.raises(DarknetError, match="left over"):
        Darknet.from_cfg(cfg).load_weights(tmp_path / "long.weights")


def test_old_header_with_32_bit_seen(tmp_path):
    cfg, _, _ = small_net(tmp_path)
    net = Darknet.from_cfg(cfg)
    write_weights(tmp_path / "old.weights", net, np.random.default_rng(1), header=(0, 1, 0, 1234))
    assert Darknet.from_cfg(cfg).load_weights(tmp_path / "old.weights") == (0, 1, 0, 1234)


def test_bad_cfg_errors_name_the_line():
    with pytest.raises(DarknetError, match="first section must be"):
        parse_cfg("[convolutional]\nfilters=3\n")
    with pytest.raises(DarknetError, match=":3: cannot parse"):
        parse_cfg("[net]\nwidth=4\nnonsense\n")
    with pytest.raises(DarknetError, match="not supported"):
        Darknet(parse_cfg("[net]\n[dropout]\n"))
    with pytest.raises(DarknetError, match="lacks 'filters'"):
        Darknet(parse_cfg("[net]\n[convolutional]\nsize=3\n"))


def _cv_rows(cfg: Path, weights: Path, blob: np.ndarray) -> np.ndarray:
    net = cv2.dnn.readNetFromDarknet(str(cfg), str(weights))
    net.setInput(np.ascontiguousarray(blob.transpose(2, 0, 1)[None]))
    outs = net.forward(net.getUnconnectedOutLayersNames())
    return outs


def test_small_random_net_matches_opencv(tmp_path):
    cfg, wpath, _ = small_net(tmp_path, seed=5)
    net = Darknet.from_cfg(cfg).eval()
    net.load_weights(wpath)
    blob = np.random.default_rng(2).random((64, 64, 3)).astype(np.float32)
    with torch.inference_mode():
        ours = decode_heads(net, net(torch.from_numpy(blob.transpose(2, 0, 1).copy())[None]))
    cv = np.concatenate([o.reshape(-1, 7) for o in _cv_rows(cfg, wpath, blob)])
    assert ours.shape == cv.shape == (3 * 32 * 32 + 3 * 64 * 64, 7)
    np.testing.assert_allclose(ours[:, :5], cv[:, :5], atol=TOL)


def sim_image() -> np.ndarray:
    """A rendered corridor with two humanoid figures (the simulator's camera)."""
    from services.hw_bridge import camera

    g = np.zeros((300, 300), bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    scene = camera.CameraScene(g, 0.05, (-5.0, -7.5))
    people = [
        camera.HumanFigure(
            1, 3.0, 0.5, 1.0, 1.75, (200, 40, 40), (40, 40, 90), (220, 180, 150), 0.3
        ),
        camera.HumanFigure(
            2, 5.0, -1.0, 2.0, 1.65, (40, 160, 40), (30, 30, 30), (150, 110, 80), 1.3
        ),
    ]
    rgb, _ = camera.render_rgbd(
        scene, (0.0, 0.0, 0.0), people, None, camera.CameraModel(), np.random.default_rng(0)
    )
    return rgb


@pytest.mark.parametrize("size", [320, 416])
def test_yolov3_tiny_matches_opencv_dnn(size):
    check(DEFAULT_DIR)
    det = YoloDetector(DEFAULT_DIR, size)
    blob, _, _, _ = letterbox(sim_image(), size)
    ours = det.raw(blob)
    cv = np.concatenate(
        [
            o.reshape(-1, 85)
            for o in _cv_rows(
                DEFAULT_DIR / "yolov3-tiny.cfg", DEFAULT_DIR / "yolov3-tiny.weights", blob
            )
        ]
    )
    n_cells = 3 * ((size // 32) ** 2 + (size // 16) ** 2)
    assert ours.shape == cv.shape == (n_cells, 85)
    np.testing.assert_allclose(ours[:, :5], cv[:, :5], atol=TOL)
    kept = cv[:, 5:] > 0
    assert kept[:, 0].sum() >= 2  # the two people are scored by OpenCV too
    np.testing.assert_allclose(ours[:, 5:][kept], cv[:, 5:][kept], atol=TOL)
    assert ours[:, 5:][~kept].max() < CV_CLASS_THRESHOLD + TOL


def test_detector_without_model_files_names_the_fix(tmp_path):
    with pytest.raises(WeightsError, match="make setup"):
        YoloDetector(tmp_path)
