"""The shipped plant detector's network: a small anchor-free, YOLOv8-layout detector (PyTorch, ``train`` extra).

Backbone of strided 3×3 convolutions with residual blocks (strides 2 … 32), a top-down feature pyramid
(strides 8, 16, 32, 64 channels each) and one head per level predicting, for every grid cell, the distances
from the cell centre to the plant box's four sides and the class scores. Exported, its output is the
YOLOv8/YOLO11 detection layout ``(1, 4 + nc, N)``: box centre x, y, width and height in input pixels, then the
``nc`` class probabilities (sigmoid), for the ``N`` cells of all levels — so it runs through the same
:mod:`rowsight.detect.onnx` backend as any user's YOLOv8 export.

About 0.4 M parameters; about 1.3 GFLOPs at 640×640.
"""

from __future__ import annotations

from typing import Any

from rowsight.core.errors import RowsightError

#: Strides of the output levels (input pixels per cell).
STRIDES: tuple[int, ...] = (8, 16, 32)


def require_torch() -> Any:
    """The ``torch`` module, or a one-line error naming the extra to install."""
    try:
        import torch
    except ImportError:
        raise RowsightError("training needs PyTorch: pip install 'rowsight[train]' (or pip install torch; the "
                            "CPU build is enough)") from None
    return torch


def build_model(num_classes: int, width: int = 32) -> Any:
    """A new, randomly initialised detector (``torch.nn.Module``).

    Args:
        num_classes: Classes predicted per cell.
        width: Channels of the first full-resolution stage; the others scale with it (×2, ×3, ×4). Wider
            is more accurate and slower (about ``width²``).

    Returns:
        The module; ``forward(images)`` takes ``(B, 3, H, W)`` float RGB in ``[0, 1]`` (``H``, ``W`` multiples
        of 32) and returns the list of per-level raw maps ``(B, 4 + nc, H / s, W / s)`` (training);
        :func:`export_wrapper` turns it into the decoded YOLOv8 layout.
    """
    torch = require_torch()
    nn = torch.nn

    def conv(c1: int, c2: int, s: int = 1, k: int = 3) -> Any:
        return nn.Sequential(nn.Conv2d(c1, c2, k, s, k // 2, bias=False), nn.BatchNorm2d(c2), nn.SiLU())

    class Block(nn.Module):  # type: ignore[misc]
        def __init__(self, c: int) -> None:
            super().__init__()
            self.a, self.b = conv(c, c // 2, k=1), conv(c // 2, c)

        def forward(self, x: Any) -> Any:
            return x + self.b(self.a(x))

    class Net(nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            w = width
            c3, c4, c5, f = w * 2, w * 3, w * 4, w * 2
            self.stem = nn.Sequential(conv(3, w // 2, 2), conv(w // 2, w, 2), Block(w))           # s4
            self.s8 = nn.Sequential(conv(w, c3, 2), Block(c3), Block(c3))                         # s8
            self.s16 = nn.Sequential(conv(c3, c4, 2), Block(c4), Block(c4))                       # s16
            self.s32 = nn.Sequential(conv(c4, c5, 2), Block(c5), conv(c5, c5, k=1))               # s32
            self.l3, self.l4, self.l5 = conv(c3, f, k=1), conv(c4, f, k=1), conv(c5, f, k=1)
            self.m3, self.m4 = conv(f, f), conv(f, f)
            self.heads = nn.ModuleList(
                nn.Sequential(conv(f, f), nn.Conv2d(f, 4 + num_classes, 1)) for _ in STRIDES)
            for h in self.heads:  # start with low scores (focal-loss prior 0.01), unit box distances
                nn.init.constant_(h[-1].bias[4:], -4.6)
                nn.init.constant_(h[-1].bias[:4], 0.0)
            self.num_classes = num_classes

        def forward(self, x: Any) -> list[Any]:
            x = self.stem(x)
            p3 = self.s8(x)
            p4 = self.s16(p3)
            p5 = self.s32(p4)
            f5 = self.l5(p5)
            f4 = self.m4(self.l4(p4) + nn.functional.interpolate(f5, scale_factor=2.0, mode="nearest"))
            f3 = self.m3(self.l3(p3) + nn.functional.interpolate(f4, scale_factor=2.0, mode="nearest"))
            return [h(f) for h, f in zip(self.heads, (f3, f4, f5), strict=True)]

    return Net()


def decode_level(raw: Any, stride: int) -> tuple[Any, Any]:
    """Boxes ``(B, HW, 4)`` x1 y1 x2 y2 (input px) and class logits ``(B, HW, nc)`` of one level's raw map.

    A cell's box sides lie ``exp(raw) · stride`` from its centre (clamped to ``e⁶ · stride``).
    """
    torch = require_torch()
    b, c, h, w = raw.shape
    ys, xs = torch.meshgrid(torch.arange(h, dtype=raw.dtype), torch.arange(w, dtype=raw.dtype), indexing="ij")
    cx = ((xs + 0.5) * stride).reshape(1, -1)
    cy = ((ys + 0.5) * stride).reshape(1, -1)
    r = raw.reshape(b, c, h * w)
    d = torch.exp(r[:, :4].clamp(max=6.0)) * stride
    boxes = torch.stack([cx - d[:, 0], cy - d[:, 1], cx + d[:, 2], cy + d[:, 3]], dim=-1)
    return boxes, r[:, 4:].transpose(1, 2)


def export_wrapper(model: Any) -> Any:
    """*model* wrapped to emit the YOLOv8 layout ``(1, 4 + nc, N)`` (cx, cy, w, h, class probabilities)."""
    torch = require_torch()

    class Export(torch.nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.m = model

        def forward(self, x: Any) -> Any:
            parts = []
            for raw, s in zip(self.m(x), STRIDES, strict=True):
                boxes, logits = decode_level(raw, s)
                cxcywh = torch.cat([(boxes[..., :2] + boxes[..., 2:]) * 0.5, boxes[..., 2:] - boxes[..., :2]], -1)
                parts.append(torch.cat([cxcywh, torch.sigmoid(logits)], -1))
            return torch.cat(parts, 1).transpose(1, 2)

    return Export().eval()


__all__ = ["STRIDES", "build_model", "decode_level", "export_wrapper", "require_torch"]
