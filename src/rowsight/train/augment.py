"""Augmentation of training samples into fixed-size crops (NumPy and OpenCV only).

A sample is first scaled as inference would scale it (the whole image letterboxed into the model's input
size), times a random zoom, then cut to a square crop; flips, quarter turns, colour jitter, blur and noise
follow. Two domain randomisations widen what the model has seen:

* **red-leaf varieties**: the green pixels inside a crop plant's box are turned red to purple (anthocyanin
  lettuce and red cabbage), on a fraction of the simulator's crops;
* **mulch and trays**: the soil (every pixel that is not green) is replaced by a flat film — white, black,
  silver or coloured, with noise and a little texture — as plastic mulch, seedling trays and benches look.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.train.data import WEED, Sample
from rowsight.vision.indices import index_u8
from rowsight.vision.threshold import apply_level, otsu_threshold


@dataclass(frozen=True)
class AugmentConfig:
    """How strongly samples are varied (probabilities per sample, ranges of factors).

    Attributes:
        crop_px: Side of the square training crop (a multiple of 32).
        input_px: The model's inference input side: the scale inference would use is ``input_px / max(H, W)``.
        zoom: Log-uniform range of the factor on that scale. Wider teaches more plant sizes.
        red_leaf_p: Probability that a simulator sample's crops are recoloured red.
        film_p: Probability that the soil is replaced by a film.
        hue_deg, saturation, value: Colour jitter: hue shift ± degrees, log-uniform factor ranges.
        blur_p, noise_p: Probabilities of a Gaussian blur (σ 0.5–1.5 px) and of sensor noise.
    """

    crop_px: int = 320
    input_px: int = 640
    zoom: tuple[float, float] = (0.6, 1.7)
    red_leaf_p: float = 0.3
    film_p: float = 0.12
    hue_deg: float = 8.0
    saturation: tuple[float, float] = (0.6, 1.4)
    value: tuple[float, float] = (0.6, 1.4)
    blur_p: float = 0.2
    noise_p: float = 0.3


def _green(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    g = index_u8("exg_rgb", image)
    return apply_level(g, otsu_threshold(g))


def _red_leaves(img: NDArray[np.uint8], xyxy: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.uint8]:
    out = img.copy()
    green = _green(img)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV).astype(np.float32)
    hue = float(rng.uniform(150.0, 185.0)) % 180.0  # OpenCV hue: 0-180; 150-180 / 0-5 = purple to red
    s_f, v_f = rng.uniform(0.5, 1.0), rng.uniform(0.35, 0.8)
    for x0, y0, x1, y1 in xyxy.astype(int):
        sl = (slice(max(y0, 0), y1), slice(max(x0, 0), x1))
        m = green[sl]
        if not m.any():
            continue
        h = hsv[sl].copy()
        h[..., 0] = np.where(m, (hue + (h[..., 0] - 60.0) * 0.3) % 180.0, h[..., 0])
        h[..., 1] = np.where(m, np.clip(h[..., 1] * s_f + 40.0, 0, 255), h[..., 1])
        h[..., 2] = np.where(m, h[..., 2] * v_f, h[..., 2])
        out[sl] = cv2.cvtColor(h.astype(np.uint8), cv2.COLOR_HSV2BGR)
    return out


def _film(img: NDArray[np.uint8], rng: np.random.Generator) -> NDArray[np.uint8]:
    plant = _green(img)
    plant = cv2.dilate(plant.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    base = rng.choice([[235, 235, 235], [25, 25, 25], [180, 180, 175], [200, 225, 235], [60, 40, 30]])
    base = np.clip(np.asarray(base, np.float32) * rng.uniform(0.8, 1.1), 0, 255)
    h, w = img.shape[:2]
    small = rng.normal(0.0, rng.uniform(3.0, 15.0), (max(h // 16, 1), max(w // 16, 1), 1)).astype(np.float32)
    texture = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)[..., None]
    film = np.clip(base[None, None, :] + texture + rng.normal(0.0, 3.0, (h, w, 1)), 0, 255).astype(np.uint8)
    return np.where(plant[..., None], img, film)


def _jitter(img: NDArray[np.uint8], cfg: AugmentConfig, rng: np.random.Generator) -> NDArray[np.uint8]:
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV).astype(np.float32)
    hsv[..., 0] = (hsv[..., 0] + rng.uniform(-cfg.hue_deg, cfg.hue_deg) / 2.0) % 180.0
    hsv[..., 1] *= math.exp(rng.uniform(*np.log(cfg.saturation)))
    hsv[..., 2] *= math.exp(rng.uniform(*np.log(cfg.value)))
    return cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2BGR)


def prescale(sample: Sample, max_side_px: int) -> Sample:
    """*sample* shrunk so that its longer side is at most *max_side_px* (boxes and labels follow); augmenting
    a pre-shrunk sample is several times cheaper and loses nothing the zoom range can reach."""
    h, w = sample.image_bgr.shape[:2]
    s = max_side_px / max(h, w)
    if s >= 1.0:
        return sample
    size = (max(1, round(w * s)), max(1, round(h * s)))
    img = cv2.resize(sample.image_bgr, size, interpolation=cv2.INTER_AREA)
    lab = None if sample.labels is None else cv2.resize(sample.labels, size, interpolation=cv2.INTER_NEAREST)
    sx, sy = size[0] / w, size[1] / h
    return Sample(img, sample.xyxy * [sx, sy, sx, sy], sample.class_ids, sample.source, sample.name, lab)


def augment(sample: Sample, cfg: AugmentConfig, rng: np.random.Generator
            ) -> tuple[NDArray[np.uint8], NDArray[np.float64], NDArray[np.int64]]:
    """One random ``(crop_px, crop_px, 3)`` BGR crop of *sample*, its boxes ``(N, 4)`` and classes ``(N,)``.

    Boxes cut by the crop keep their visible part; those with less than a third of their area (or under
    3 px a side) left are dropped.
    """
    img, boxes, cls = sample.image_bgr, sample.xyxy.copy(), sample.class_ids.copy()
    if sample.source == "sim" and rng.random() < cfg.red_leaf_p:
        img = _red_leaves(img, boxes[cls != WEED], rng)
    if rng.random() < cfg.film_p:
        img = _film(img, rng)
    h, w = img.shape[:2]
    s = cfg.input_px / max(h, w) * math.exp(rng.uniform(*np.log(cfg.zoom)))
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    boxes = boxes * s
    c = cfg.crop_px
    x0 = int(rng.integers(0, max(nw - c, 0) + 1))
    y0 = int(rng.integers(0, max(nh - c, 0) + 1))
    out = np.full((c, c, 3), 114, np.uint8)
    part = img[y0:y0 + c, x0:x0 + c]
    out[:part.shape[0], :part.shape[1]] = part
    area0 = np.prod(boxes[:, 2:] - boxes[:, :2], axis=1) if len(boxes) else np.zeros(0)
    boxes = boxes - [x0, y0, x0, y0]
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, min(c, part.shape[1]))
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, min(c, part.shape[0]))
    bw, bh = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    keep = (bw >= 3) & (bh >= 3) & (bw * bh >= area0 / 3.0)
    boxes, cls = boxes[keep], cls[keep]
    if rng.random() < 0.5:
        out = out[:, ::-1]
        boxes[:, [0, 2]] = c - boxes[:, [2, 0]]
    if rng.random() < 0.5:
        out = out[::-1]
        boxes[:, [1, 3]] = c - boxes[:, [3, 1]]
    if rng.random() < 0.5:  # transpose (with the flips: any quarter turn)
        out = out.transpose(1, 0, 2)
        boxes = boxes[:, [1, 0, 3, 2]]
    out = _jitter(np.ascontiguousarray(out), cfg, rng)
    if rng.random() < cfg.blur_p:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.5, 1.5))
    if rng.random() < cfg.noise_p:
        out = np.clip(out + rng.normal(0.0, rng.uniform(2.0, 8.0), out.shape), 0, 255).astype(np.uint8)
    return out, boxes, cls


__all__ = ["AugmentConfig", "augment", "prescale"]
