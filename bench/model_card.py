"""Write the shipped model's card: how it was made (from its own metadata) and what it measured.

Usage::

    python bench/model_card.py --model src/rowsight/models/plants.onnx \\
        --results bench/results/learned_detector.json --out src/rowsight/models/plants.json
    python bench/model_card.py --model src/rowsight/models/cropweed.onnx \\
        --results bench/results/learned_detector.json --out src/rowsight/models/cropweed.json

The card is package data beside the model: its command, data (which images it trained on and which it never
saw), training configuration, recommended thresholds and the held-out numbers of its fold (and of the
cross-validation) from ``bench/learned_detector.py``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def classifier_card(model: Path, meta: dict, res: dict) -> dict:
    """The crop classifier's card (its metadata's provenance and the ``onnx+classifier`` numbers of its fold)."""
    prov = meta.get("provenance", {})
    fold = prov.get("config", {}).get("hold_out_fold")
    key = f"onnx+classifier fold {fold}"
    return {
        "model": model.name,
        "bytes": model.stat().st_size,
        "kind": "crop/weed classifier: plant features (rowsight.vision.plant_features) -> P(crop); gradient-boosted "
                "trees exported with skl2onnx",
        "crop": meta.get("crop"),
        "features": meta.get("features"),
        "features_version": meta.get("features_version"),
        "made_by": prov.get("command"),
        "data": prov.get("data"),
        "plants": prov.get("plants"),
        "config": prov.get("config"),
        "measured_on_images_it_never_saw (with the fold's detector)": {
            "cwfid": res.get("cwfid", {}).get(key), "skopje": res.get("skopje", {}).get(key)},
        "cross_validation": {"cwfid": res.get("cwfid", {}).get("onnx+classifier pooled"),
                             "skopje": res.get("skopje", {}).get("onnx+classifier pooled")},
        "speed_one_core": res.get("speed"),
        "measured_by": "python bench/learned_detector.py --cwfid ../shared/data/cwfid --skopje ../shared/data/skopje "
                       "--models fold0.onnx fold1.onnx --classifiers cw0.onnx cw1.onnx "
                       "--json bench/results/learned_detector.json",
        "licence": "Apache-2.0, trained by rowsight; the training images (CWFID, Skopje) are research-only and not "
                   "shipped",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--results", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(a.model)).metadata_props}
    prov = json.loads(meta.get("rowsight", "{}"))
    res = json.loads(a.results.read_text())
    if prov.get("kind") == "crop_weed":
        a.out.write_text(json.dumps(classifier_card(a.model, prov, res), indent=1, sort_keys=True) + "\n")
        print(f"wrote {a.out}")
        return
    fold = prov.get("hold_out_fold")
    key = f"onnx fold {fold}"
    card = {
        "model": a.model.name,
        "bytes": a.model.stat().st_size,
        "layout": "YOLOv8 detection (1, 4 + nc, N), input (1, 3, 640, 640) RGB / 255, letterboxed with 114",
        "class_names": prov.get("class_names"),
        "made_by": prov.get("command"),
        "data": prov.get("data"),
        "train_config": prov.get("train_config"),
        "train_seconds": prov.get("train_seconds"),
        "recommended": prov.get("recommended"),
        "measured_on_images_it_never_saw": {
            "cwfid": res.get("cwfid", {}).get(key),
            "skopje": res.get("skopje", {}).get(key),
        },
        "cross_validation": {"cwfid": res.get("cwfid", {}).get("onnx pooled"),
                             "skopje": res.get("skopje", {}).get("onnx pooled")},
        "speed_one_core": res.get("speed"),
        "measured_by": "python bench/learned_detector.py --cwfid ../shared/data/cwfid --skopje ../shared/data/skopje "
                       "--models fold0.onnx fold1.onnx --json bench/results/learned_detector.json",
        "licence": "Apache-2.0, trained from scratch by rowsight (no third-party weights); the training images "
                   "(CWFID, Skopje) are research-only and not shipped",
    }
    a.out.write_text(json.dumps(card, indent=1, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
