"""Small synthetic field scenes for detector tests (green discs and leaves on textured soil)."""

from __future__ import annotations

import cv2
import numpy as np

SOIL_BGR = (62, 92, 128)
LEAF_BGR = (50, 160, 80)


def soil(h: int = 240, w: int = 320, seed: int = 0, noise: float = 6.0) -> np.ndarray:
    """Brown soil with low-frequency shading and pixel noise, ``(h, w, 3)`` uint8 BGR."""
    rng = np.random.default_rng(seed)
    shade = cv2.resize(rng.uniform(0.85, 1.15, (h // 20 + 2, w // 20 + 2)).astype(np.float32), (w, h))
    grain = rng.normal(0, noise, (h, w, 1)).astype(np.float32)
    img = shade[..., None] * np.array(SOIL_BGR, np.float32) + grain
    return np.clip(img, 0, 255).astype(np.uint8)


def scene(
    plants: list[tuple[int, int, int]], h: int = 240, w: int = 320, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Soil with green discs ``(cx, cy, radius)``; returns the image and the true vegetation mask."""
    img = soil(h, w, seed)
    mask = np.zeros((h, w), np.uint8)
    for cx, cy, r in plants:
        cv2.circle(img, (cx, cy), r, LEAF_BGR, -1)
        cv2.circle(mask, (cx, cy), r, 1, -1)
    return img, mask.astype(bool)
