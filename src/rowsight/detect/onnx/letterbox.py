"""Letterboxing as the YOLO exporters' predictors do it, and its inverse for boxes and masks.

Forward (ultralytics ``LetterBox`` with ``auto=False``, ``scaleup=True``, ``center=True``): the image is scaled
by ``r = min(H_in / h, W_in / w)`` (aspect kept) to ``(round(h r), round(w r))`` with ``cv2.INTER_LINEAR``, then
padded to the input size with grey 114, the padding split as ultralytics splits it: with ``d`` the padding of an
axis, ``round(d / 2 - 0.1)`` before and ``round(d / 2 + 0.1)`` after (Python rounding, so an odd padding puts the
extra pixel after: 35 → 17 + 18). The network input is RGB, ``(1, 3, H_in, W_in)``, float in ``[0, 1]``.

Inverse: network boxes are in input pixels; the padding is subtracted and each axis divided by its own exact
resize ratio (``round(w r) / w``; ultralytics' ``scale_boxes`` divides both by ``r``, which differs by under one
input pixel), then clipped to the image. Masks are cut to the unpadded region and resized to the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

#: Grey value of the letterbox padding (every channel), as the YOLO exporters train and predict with.
PAD_VALUE = 114


@dataclass(frozen=True)
class Letterbox:
    """How one image was fitted into the network input.

    Attributes:
        image_hw: ``(h, w)`` of the original image, pixels.
        input_hw: ``(H_in, W_in)`` of the network input, pixels.
        scale: ``r = min(H_in / h, W_in / w)``, input pixels per image pixel.
        resized_hw: ``(round(h r), round(w r))``: the image's size inside the input, pixels.
        top, bottom, left, right: Padding on each side, input pixels.
    """

    image_hw: tuple[int, int]
    input_hw: tuple[int, int]
    scale: float
    resized_hw: tuple[int, int]
    top: int
    bottom: int
    left: int
    right: int


def letterbox_geometry(image_hw: tuple[int, int], input_hw: tuple[int, int]) -> Letterbox:
    """The letterbox of an image of ``(h, w)`` pixels in an input of ``(H_in, W_in)`` pixels.

    Args:
        image_hw: ``(h, w)`` of the image, both ≥ 1.
        input_hw: ``(H_in, W_in)`` of the network input, both ≥ 1.

    Returns:
        The scale, resized size and padding (see :class:`Letterbox`).
    """
    h, w = int(image_hw[0]), int(image_hw[1])
    hi, wi = int(input_hw[0]), int(input_hw[1])
    r = min(hi / h, wi / w)
    new_h, new_w = max(1, min(hi, round(h * r))), max(1, min(wi, round(w * r)))
    dh, dw = (hi - new_h) / 2, (wi - new_w) / 2
    top, bottom = round(dh - 0.1), round(dh + 0.1)  # Python's round, as the exporters: an odd pad's extra px after
    left, right = round(dw - 0.1), round(dw + 0.1)
    return Letterbox((h, w), (hi, wi), r, (new_h, new_w), top, bottom, left, right)


def letterbox_image(image_bgr: NDArray[np.uint8], input_hw: tuple[int, int],
                    dtype: type[np.floating] = np.float32) -> tuple[NDArray[np.floating], Letterbox]:
    """The network input for one BGR image.

    Args:
        image_bgr: ``(h, w, 3)`` uint8 BGR image (not modified).
        input_hw: ``(H_in, W_in)`` of the network input, pixels.
        dtype: Floating type of the input tensor (``np.float32``, or ``np.float16`` for half models).

    Returns:
        The ``(1, 3, H_in, W_in)`` RGB tensor with values in ``[0, 1]`` (padding ``114 / 255``), C-contiguous, and
        the :class:`Letterbox` that maps network outputs back to the image.
    """
    lb = letterbox_geometry(image_bgr.shape[:2], input_hw)
    new_h, new_w = lb.resized_hw
    img = image_bgr
    if (new_h, new_w) != lb.image_hw:
        img = cv2.resize(image_bgr, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    padded = cv2.copyMakeBorder(img, lb.top, lb.bottom, lb.left, lb.right, cv2.BORDER_CONSTANT,
                                value=(PAD_VALUE, PAD_VALUE, PAD_VALUE))
    chw = padded[:, :, ::-1].transpose(2, 0, 1)  # BGR → RGB, HWC → CHW (a view; the copy below owns it)
    blob = np.ascontiguousarray(chw[None], dtype=np.float32) / np.float32(255.0)  # as the exporters: x / 255
    return blob.astype(dtype, copy=False), lb


def boxes_to_image(xyxy_in: NDArray[np.float64], lb: Letterbox) -> NDArray[np.float64]:
    """Boxes from network input pixels back to image pixels, clipped to the image.

    Args:
        xyxy_in: ``(N, 4)`` boxes ``[x1, y1, x2, y2]`` in input pixels.
        lb: The letterbox of the image.

    Returns:
        ``(N, 4)`` float64 boxes in image pixels, inside ``[0, w] × [0, h]`` (a box in the padding collapses to
        zero width or height).
    """
    h, w = lb.image_hw
    sy, sx = lb.resized_hw[0] / h, lb.resized_hw[1] / w
    b = np.array(xyxy_in, dtype=np.float64).reshape(-1, 4)
    b[:, [0, 2]] = np.clip((b[:, [0, 2]] - lb.left) / sx, 0.0, w)
    b[:, [1, 3]] = np.clip((b[:, [1, 3]] - lb.top) / sy, 0.0, h)
    return b


def masks_to_image(masks_in: NDArray[np.bool_], lb: Letterbox) -> NDArray[np.bool_]:
    """Instance masks from the network input back to the image.

    The unpadded part of each mask is resized to the image with ``cv2.INTER_LINEAR`` (of 0/255) and thresholded
    at half, so an edge lands where the input mask's edge maps to.

    Args:
        masks_in: ``(N, H_in, W_in)`` bool masks in input pixels.
        lb: The letterbox of the image.

    Returns:
        ``(N, h, w)`` bool masks in image pixels.
    """
    h, w = lb.image_hw
    new_h, new_w = lb.resized_hw
    out = np.zeros((len(masks_in), h, w), dtype=bool)
    for i, m in enumerate(masks_in):
        inner = np.ascontiguousarray(m[lb.top:lb.top + new_h, lb.left:lb.left + new_w], dtype=np.uint8) * np.uint8(255)
        if (new_h, new_w) != (h, w):
            inner = cv2.resize(inner, (w, h), interpolation=cv2.INTER_LINEAR)
        out[i] = inner > 127
    return out


def box_masks(xyxy: NDArray[np.float64], hw: tuple[int, int]) -> NDArray[np.bool_]:
    """``(N, H, W)`` masks of the pixels inside each box: column ``c`` with ``x1 <= c < x2``, row likewise.

    This is the YOLO exporters' ``crop_mask`` rule (a pixel by its index, not its centre).

    Args:
        xyxy: ``(N, 4)`` boxes in pixels of an ``hw`` image.
        hw: ``(H, W)`` of the masks.
    """
    hh, ww = int(hw[0]), int(hw[1])
    b = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    cols = np.arange(ww, dtype=np.float64)
    rows = np.arange(hh, dtype=np.float64)
    in_x = (cols[None, :] >= b[:, 0:1]) & (cols[None, :] < b[:, 2:3])
    in_y = (rows[None, :] >= b[:, 1:2]) & (rows[None, :] < b[:, 3:4])
    return in_y[:, :, None] & in_x[:, None, :]


__all__ = ["PAD_VALUE", "Letterbox", "box_masks", "boxes_to_image", "letterbox_geometry", "letterbox_image",
           "masks_to_image"]
