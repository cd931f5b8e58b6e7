"""``rowsight train radius``: the learned radius correction of the fertilizing characterizer (scikit-learn → ONNX).

Data: simulated strip scenes (:mod:`rowsight.sim.strips`) of the seeds given, each its own field, light, camera
height and pitch. Each scene's frames go through the characterizer with the correction off; every plant view
measured with depth that matches a whole true plant (:func:`rowsight.eval.fertilize.match_views`, the
evaluation's own rule) gives one sample: its features (:data:`~rowsight.detect.radius_model.RADIUS_FEATURES`)
and the target ``R_true / R``.

The model: scikit-learn's ``GradientBoostingRegressor`` with the absolute-error loss (the metric, e_R, is a
mean absolute error), exported with skl2onnx. Before the final fit on every scene, a cross-validation by scene
(``folds`` groups of whole scenes, never a scene's views on both sides) measures the radius error with and
without the correction; the metadata JSON beside the model keeps those numbers, the seeds and the command.

Seeds: the benches' report seeds are 0–29 and the characterizer's tuning seeds 100–119; train on others (the
shipped model: 300–539).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError, RowsightError
from rowsight.detect.characterize import CharacterizerConfig, PlantCharacterizer
from rowsight.detect.radius_model import RADIUS_FEATURES
from rowsight.eval.fertilize import complete_views, match_views
from rowsight.io.strips_scene import read_strips_scene
from rowsight.train.cropweed import format_seeds

#: Seeds the benches report on or the characterizer was tuned on: never training data.
RESERVED_SEEDS = frozenset(range(0, 30)) | frozenset(range(100, 120))


@dataclass(frozen=True)
class RadiusTraining:
    """What ``rowsight train radius`` does (fields mirror its options)."""

    out: Path
    seeds: tuple[int, ...]
    work: Path
    frames: int = 8
    trees: int = 400
    depth: int = 4
    learning_rate: float = 0.05
    max_change: float = 0.1
    folds: int = 5
    seed: int = 0
    min_samples: int = 200


def _require() -> Any:
    try:
        import skl2onnx
        import sklearn.ensemble
    except ImportError:
        raise RowsightError("training the radius model needs scikit-learn and skl2onnx: "
                            "pip install 'rowsight[train]'") from None
    return sklearn.ensemble, skl2onnx


def scene_samples(scene_dir: Path, characterizer: PlantCharacterizer
                  ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.float64]]:
    """``(N, F)`` features, ``(N,)`` true radii and ``(N,)`` radii before the correction of one scene's plant views
    (measured with depth, finite features, matched to a true plant clear of the image border)."""
    scene = read_strips_scene(scene_dir)
    gt = {p.id: p for p in scene.gt_plants}
    X: list[NDArray[np.float32]] = []
    r_true: list[float] = []
    r_est: list[float] = []
    for k, fr in enumerate(scene.frames):
        img = scene.load(k)
        res = characterizer.characterize_full(img.rgb, scene.camera, nir=img.nir, red=img.red, depth_m=img.depth_m)
        plants = res.plants
        ids = sorted(i for i in complete_views(scene, k) if i in gt)
        if not ids or len(plants) == 0:
            continue
        true_xy = fr.T_field_robot.inverse().apply(np.array([gt[i].centre_xy_field_m for i in ids]).reshape(-1, 2))
        m = match_views(true_xy, np.array([gt[i].radius_m for i in ids]), np.asarray(plants.xyz_m)[:, :2])
        depth_used = np.asarray(plants.data["depth_used"], bool)
        for a, b in m.matches:
            f = res.radius_features[b]
            if depth_used[b] and np.isfinite(f).all():
                X.append(f)
                r_true.append(gt[ids[a]].radius_m)
                r_est.append(float(plants.data["radius_m"][b]))
    feats = np.array(X, np.float32).reshape(-1, len(RADIUS_FEATURES))
    return feats, np.array(r_true), np.array(r_est)


def _fit(ensemble: Any, job: RadiusTraining, X: NDArray[np.float32], y: NDArray[np.float64]) -> Any:
    return ensemble.GradientBoostingRegressor(loss="absolute_error", n_estimators=job.trees, max_depth=job.depth,
                                              learning_rate=job.learning_rate, subsample=0.8,
                                              random_state=job.seed).fit(X, y)


def _errors(r_true: NDArray[np.float64], r: NDArray[np.float64], groups: NDArray[np.int64]) -> dict[str, float]:
    """Pooled e_R (%, the evaluation's: sum |ΔR| / sum R) and its worst and median scene."""
    per = [100 * np.abs(r[groups == g] - r_true[groups == g]).sum() / r_true[groups == g].sum()
           for g in np.unique(groups)]
    return {"e_R_pct": round(float(100 * np.abs(r - r_true).sum() / r_true.sum()), 3),
            "e_R_pct_worst_scene": round(float(max(per)), 3), "e_R_pct_median_scene": round(float(np.median(per)), 3)}


def train_radius(job: RadiusTraining, command: str, progress: Callable[[str, int, int], None] | None = None) -> Path:
    """Simulate (or reuse) the scenes, collect samples, cross-validate, fit and write ``job.out`` and its JSON.

    Raises:
        InputError: Reserved or no seeds, or too few samples.
        RowsightError: scikit-learn or skl2onnx (the ``train`` extra) is not installed.
    """
    ensemble, skl2onnx = _require()
    bad = sorted(set(job.seeds) & RESERVED_SEEDS)
    if bad:
        raise InputError("--seeds", "seeds outside the benches' report (0-29) and tuning (100-119) seeds",
                         ", ".join(map(str, bad[:10])))
    from rowsight.sim.strips import simulate_strips

    t0 = time.perf_counter()
    ch = PlantCharacterizer(replace(CharacterizerConfig(), radius_model="none"))
    parts: list[tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.float64]]] = []
    for i, s in enumerate(job.seeds):
        if progress is not None:
            progress("scenes", i, len(job.seeds))
        scene = job.work / f"strips{s}"
        if not (scene / "scene.json").is_file():
            simulate_strips(s, out=scene, frames=job.frames)
        parts.append(scene_samples(scene, ch))
    X = np.concatenate([p[0] for p in parts])
    r_true = np.concatenate([p[1] for p in parts])
    r_est = np.concatenate([p[2] for p in parts])
    groups = np.concatenate([np.full(len(p[1]), i) for i, p in enumerate(parts)])
    if len(X) < max(job.min_samples, 2 * max(job.folds, 2)):
        raise InputError("--seeds", f"scenes giving at least {job.min_samples} plant views", f"{len(X)} views")
    y = r_true / r_est
    folds = np.asarray(groups) % max(job.folds, 2)
    r_cv = np.empty_like(r_est)
    for f in np.unique(folds):
        if progress is not None:
            progress("folds", int(f), max(job.folds, 2))
        tr = folds != f
        m = _fit(ensemble, job, X[tr], y[tr])
        r_cv[~tr] = r_est[~tr] * np.clip(m.predict(X[~tr]), 1 - job.max_change, 1 + job.max_change)
    model = _fit(ensemble, job, X, y)
    onx = skl2onnx.to_onnx(model, X[:1], target_opset={"": 17, "ai.onnx.ml": 3})
    job.out.parent.mkdir(parents=True, exist_ok=True)
    job.out.write_bytes(onx.SerializeToString())
    meta = {
        "format": "rowsight-radius-model", "version": 1, "features": list(RADIUS_FEATURES),
        "max_change": job.max_change, "target": "R_true / R (R: the characterizer's radius before the correction)",
        "model": f"sklearn GradientBoostingRegressor(loss=absolute_error, n_estimators={job.trees}, "
                 f"max_depth={job.depth}, learning_rate={job.learning_rate}, subsample=0.8)",
        "data": f"simulated strips scenes, seeds {format_seeds(job.seeds)}, {job.frames} frames each",
        "seeds": format_seeds(job.seeds), "frames": job.frames, "samples": len(X), "command": command,
        "cross_validation": {"folds": max(job.folds, 2), "by": "whole scenes",
                             "before": _errors(r_true, r_est, groups), "after": _errors(r_true, r_cv, groups)},
        "train_seconds": round(time.perf_counter() - t0, 1), "bytes": job.out.stat().st_size,
        "sklearn": __import__("sklearn").__version__, "skl2onnx": skl2onnx.__version__,
    }
    job.out.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    return job.out


__all__ = ["RESERVED_SEEDS", "RadiusTraining", "scene_samples", "train_radius"]
