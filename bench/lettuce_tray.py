"""Plants found on the lettuce tray (``lettuce_rgbd/rgb``: 5 dates, 40 lettuces, 20 red-leaf, 20 green).

Usage::

    python bench/lettuce_tray.py DATA_DIR --out OVERLAYS_DIR [--model FILE.onnx] [--json OUT]

The set has no ground truth. For each date this writes ``OVERLAYS_DIR/<date>_<detector>.png``: the image
with every box numbered, for the learned detector (the shipped model, or ``--model``) and the vegetation
detector, and prints the number of boxes. The plant views found as one box each, and the boxes holding two
or more plants, are then counted by eye on those overlays and recorded with the date in
``bench/results/lettuce_tray.md`` (the set is for evaluation only: nothing is trained or tuned on it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.core.frame import Frame
from rowsight.detect.base import create_detector


def overlay(img: np.ndarray, xyxy: np.ndarray, scale: float = 1.5) -> np.ndarray:
    """*img* enlarged by *scale* with each box drawn and numbered from 1."""
    out = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    for k, (x0, y0, x1, y1) in enumerate(np.asarray(xyxy) * scale, start=1):
        p0, p1 = (int(x0), int(y0)), (int(x1), int(y1))
        cv2.rectangle(out, p0, p1, (255, 0, 255), 2)
        cv2.putText(out, str(k), (p0[0] + 3, p0[1] + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 3)
        cv2.putText(out, str(k), (p0[0] + 3, p0[1] + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path, help="lettuce_rgbd folder (rgb/*.png)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the numbered overlays")
    ap.add_argument("--model", type=Path, help="ONNX model (default: the shipped one)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    images = sorted((a.data / "rgb").glob("*.png"))
    if not images:
        raise SystemExit(f"{a.data / 'rgb'}: expected PNG images, got none")
    a.out.mkdir(parents=True, exist_ok=True)
    detectors = {"onnx": create_detector("onnx", model=a.model), "vegetation": create_detector("vegetation")}
    res: dict[str, Any] = {}
    lines = ["| date | " + " | ".join(f"{n} boxes" for n in detectors) + " |",
             "|---|" + "---:|" * len(detectors)]
    for i, p in enumerate(images):
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        date = p.stem.replace("image_", "")[:10]
        counts = []
        for name, det in detectors.items():
            d = det.detect(Frame(img, i, 0.0, name=p.name))
            cv2.imwrite(str(a.out / f"{date}_{name}.png"), overlay(img, d.xyxy))
            res.setdefault(date, {})[name] = {"boxes": len(d), "xyxy": np.round(d.xyxy, 1).tolist()}
            counts.append(str(len(d)))
        lines.append(f"| {date} | " + " | ".join(counts) + " |")
    emit("\n".join(lines), None, a.json, res)


if __name__ == "__main__":
    main()
