"""``rowsight train leaf``: the leaf-obstruction superpixel classifier (scikit-learn Random Forest → ONNX).

Data: frames rendered by the under-canopy corridor simulator (:mod:`rowsight.sim.corridor`) of many seeds,
each seed its own look (textures, leaf shapes, light, crop stage, camera height and pitch). :class:`FrameRecipe`
says which: poses drawn anywhere along the corridor (random arc length, lateral offset and heading; a few
before the row entrance), poses 0.8–1.8 m before the blocking obstacle that half the seeds are drawn with
(``obstacle_probability``), and a short drive along the centre line past the leaves that hang into the
corridor (half the seeds are drawn fully grown with many of them: some cover the lens for a frame). Keep the
training seeds disjoint from the seeds a bench reports on (the bench reports on 0–29 and tunes on 100–119;
training defaults to 200–259); every seed has its own look, so held-out seeds are looks never trained on.

Labels: the simulator's per-pixel labels map onto :data:`~rowsight.nav.obstruction_model.CLASSES` by
:data:`SIM_LABEL_CLASS`:

========== ========== =========================================================================
sim label  class      why
========== ========== =========================================================================
0 sky      sky
1 soil     ground
2 stalk    leaf       the paper's "leaf" is every plant part; a standing row stalk never blocks
3 leaf     leaf
4 weed     leaf       green plant matter like the leaves (colour is what the classifier sees); the
                      robot drives over it, as it drives through leaves
5 obstacle obstacle   a crate or a stalk lodged across the corridor: the robot must stop
========== ========== =========================================================================

Each superpixel of the segmentation the model will run with
(:func:`rowsight.nav.obstruction_features.frame_features`; the model records it) is one sample, labelled with
the class of most of its pixels (at full resolution) and weighted by its pixel count, so the forest is fitted
to per-pixel accuracy; ``obstacle_weight`` multiplies the obstacle samples' weights (obstacles are rare, and
missing one is the costly error).

The model: scikit-learn's ``RandomForestClassifier`` exported with skl2onnx, stamped with the metadata
:class:`~rowsight.nav.obstruction_model.LeafClassifier` checks; a JSON of the same metadata goes beside it
(``leaf_rf.json``). The ``train`` extra holds both libraries; running the model needs ONNX Runtime only.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError, RowsightError
from rowsight.core.transforms import Pose2D
from rowsight.nav.obstruction_features import FAST_CHANNELS, FAST_STATS, Segmentation, feature_names, frame_features
from rowsight.nav.obstruction_model import CLASSES, SIM_LABEL_CLASS, LeafModelInfo
from rowsight.train.cropweed import format_seeds

#: Default training seeds (disjoint from the bench's report seeds 0–29 and tuning seeds 100–119).
TRAIN_SEEDS = range(200, 260)


def _require() -> tuple[Any, Any]:
    try:
        import skl2onnx
        import sklearn.ensemble
    except ImportError:
        raise RowsightError("training the leaf-obstruction model needs scikit-learn and skl2onnx: "
                            "pip install 'rowsight[train]'") from None
    return sklearn.ensemble, skl2onnx


def label_classes(labels: NDArray[np.integer]) -> NDArray[np.uint8]:
    """``(H, W)`` class ids (:data:`CLASSES`) of simulator labels ``(H, W)`` (unknown labels → ground)."""
    lab = np.asarray(labels)
    return SIM_LABEL_CLASS[np.clip(lab, 0, len(SIM_LABEL_CLASS) - 1).astype(np.intp)]


def superpixel_targets(sp_labels: NDArray[np.int32], classes_full: NDArray[np.uint8]
                       ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Majority class ``(K,)`` and full-resolution pixel count ``(K,)`` of each superpixel.

    Args:
        sp_labels: ``(h, w)`` superpixels ``0 … K−1`` at working resolution.
        classes_full: ``(H, W)`` class ids at full resolution (the superpixels are upsampled, nearest).
    """
    h, w = sp_labels.shape
    hh, ww = classes_full.shape
    rows = np.minimum((np.arange(hh) * h) // hh, h - 1)
    cols = np.minimum((np.arange(ww) * w) // ww, w - 1)
    sp_full = sp_labels[rows[:, None], cols[None, :]].astype(np.int64)
    k = int(sp_labels.max(initial=-1)) + 1
    counts = np.bincount((sp_full * len(CLASSES) + classes_full).ravel(), minlength=k * len(CLASSES))
    counts = counts.reshape(k, len(CLASSES))
    return np.argmax(counts, axis=1).astype(np.int64), counts.sum(axis=1).astype(np.float64)


def _along(world: Any, s_m: NDArray[np.float64], lateral_m: NDArray[np.float64], dyaw_rad: NDArray[np.float64]
           ) -> list[Pose2D]:
    xy, yaw = world.line.at(s_m)
    xy = xy + np.column_stack([-np.sin(yaw), np.cos(yaw)]) * lateral_m[:, None]
    return [Pose2D(float(p[0]), float(p[1]), float(a)) for p, a in zip(xy, yaw + dyaw_rad, strict=True)]


def sample_poses(world: Any, n: int, rng: np.random.Generator) -> list[Pose2D]:
    """*n* robot poses in *world*'s corridor: random arc length (from 1.5 m before the entrance to 2 m before
    the exit), lateral offset (±0.15 m) and heading (±10°) relative to the centre line."""
    s = rng.uniform(max(world.entrance_s_m - 1.5, 0.0), world.exit_s_m - 2.0, n)
    return _along(world, s, rng.uniform(-0.15, 0.15, n), np.deg2rad(rng.uniform(-10.0, 10.0, n)))


def obstacle_poses(world: Any, n: int, rng: np.random.Generator) -> list[Pose2D]:
    """*n* poses 0.8–1.8 m (robot origin) before *world*'s obstacle, near the centre line (random poses when
    the world has none)."""
    if world.obstacle is None:
        return sample_poses(world, n, rng)
    s = float(world.obstacle.s_m) - rng.uniform(0.8, 1.8, n)
    return _along(world, s, rng.uniform(-0.06, 0.06, n), np.deg2rad(rng.uniform(-4.0, 4.0, n)))


def scan_poses(world: Any, n: int, rng: np.random.Generator, step_m: float = 0.1) -> list[Pose2D]:
    """*n* consecutive centre-line poses *step_m* apart from a random arc length inside the rows: driving past
    the leaves that hang into the corridor (some of them cover the lens for a frame or two)."""
    s0 = rng.uniform(world.entrance_s_m + 2.0, max(world.exit_s_m - 2.0 - n * step_m, world.entrance_s_m + 2.0))
    s = s0 + step_m * np.arange(n)
    return _along(world, s, rng.uniform(-0.03, 0.03, n), np.zeros(n))


@dataclass(frozen=True)
class FrameRecipe:
    """Which frames of each corridor seed to render.

    Attributes:
        random_frames: Poses anywhere along the corridor (:func:`sample_poses`).
        obstacle_frames: Poses before the obstacle (:func:`obstacle_poses`), in seeds that have one.
        scan_frames: Consecutive poses past hanging leaves (:func:`scan_poses`).
        obstacle_share: Share of seeds drawn with a blocking obstacle.
        leafy_share: Share of seeds drawn fully grown with many leaves hanging into the corridor
            (``intruding_leaf_rate`` :data:`LEAFY_RATE`), where leaves cover the view more often.
    """

    random_frames: int = 6
    obstacle_frames: int = 3
    scan_frames: int = 4
    obstacle_share: float = 0.5
    leafy_share: float = 0.5

    def key(self) -> str:
        return (f"r{self.random_frames}o{self.obstacle_frames}s{self.scan_frames}"
                f"p{self.obstacle_share:g}l{self.leafy_share:g}")


#: ``intruding_leaf_rate`` of the leafy seeds.
LEAFY_RATE = 0.5


@dataclass(frozen=True, eq=False)
class RenderedFrame:
    """One simulator frame: its seed, kind (``"random"``, ``"obstacle"``, ``"scan"``), image, labels, camera."""

    seed: int
    kind: str
    image_bgr: NDArray[np.uint8]
    labels: NDArray[np.uint8]
    camera: Camera


def _render_seed(sd: int, recipe: FrameRecipe) -> list[RenderedFrame]:
    from rowsight.sim.corridor import CorridorConfig, CorridorWorld

    rng = np.random.default_rng([int(sd), 20261217])
    obstacle = bool(rng.random() < recipe.obstacle_share)
    leafy = bool(rng.random() < recipe.leafy_share)
    cfg = CorridorConfig(obstacle_probability=1.0 if obstacle else 0.0,
                         **({"intruding_leaf_rate": LEAFY_RATE, "growth_stage": (0.7, 1.0)} if leafy else {}))
    world = CorridorWorld.generate(int(sd), cfg)
    poses = [("random", p) for p in sample_poses(world, recipe.random_frames, rng)]
    if world.obstacle is not None:
        poses += [("obstacle", p) for p in obstacle_poses(world, recipe.obstacle_frames, rng)]
    poses += [("scan", p) for p in scan_poses(world, recipe.scan_frames, rng)]
    out = []
    for kind, pose in poses:
        f = world.render(pose)
        out.append(RenderedFrame(int(sd), kind, f.image_bgr, f.labels, world.camera))
    return out


def _cached_seed(sd: int, recipe: FrameRecipe, cache: Path) -> list[RenderedFrame]:
    import cv2

    from rowsight.io.calibration import load_camera, save_opencv_yaml

    folder = cache / f"seed{int(sd)}_{recipe.key()}"
    index = folder / "frames.json"
    if index.is_file():
        kinds = json.loads(index.read_text())["kinds"]
        cam = load_camera(folder / "calib.yaml", min_depression_deg=3.0)
        return [RenderedFrame(int(sd), k, cv2.imread(str(folder / f"{i:03d}.png"), cv2.IMREAD_COLOR),
                              cv2.imread(str(folder / f"{i:03d}_labels.png"), cv2.IMREAD_GRAYSCALE), cam)
                for i, k in enumerate(kinds)]
    frames = _render_seed(sd, recipe)
    folder.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:03d}.png"), f.image_bgr)
        cv2.imwrite(str(folder / f"{i:03d}_labels.png"), f.labels)
    save_opencv_yaml(frames[0].camera, folder / "calib.yaml")
    index.write_text(json.dumps({"seed": int(sd), "kinds": [f.kind for f in frames]}))
    return frames


def corridor_frames(seeds: Sequence[int], recipe: FrameRecipe | None = None, cache: Path | None = None
                    ) -> Iterator[RenderedFrame]:
    """The frames of *recipe* of each corridor seed (each seed's frames depend on that seed only).

    Args:
        seeds: Corridor seeds.
        recipe: Which frames (default :class:`FrameRecipe`).
        cache: A folder keeping the rendered frames as PNG (reused by later calls with the same recipe);
            ``None`` renders in memory.
    """
    recipe = recipe or FrameRecipe()
    for sd in seeds:
        yield from (_render_seed(sd, recipe) if cache is None else _cached_seed(sd, recipe, Path(cache)))


@dataclass(frozen=True)
class LeafTraining:
    """What to train on and how (mirrors ``rowsight train leaf``'s options).

    Attributes:
        out: The ``.onnx`` file to write (the metadata JSON goes beside it, ``.json``).
        seeds: Corridor seeds to render (keep them apart from the report seeds 0–29 and tuning 100–119).
        recipe: Which frames of each seed (:class:`FrameRecipe`).
        trees: Trees of the forest. More average out noise (the model grows linearly).
        depth: Largest depth of each tree. Deeper fits finer colour boundaries, and the model grows ~2^depth.
        min_samples_leaf: Smallest superpixel count in a tree leaf (larger: smaller, smoother trees).
        obstacle_weight: Weight factor of obstacle superpixels.
        channels: Feature channels (:data:`~rowsight.nav.obstruction_features.CHANNEL_RANGES`).
        stats: Feature statistics (:data:`~rowsight.nav.obstruction_features.STATS`).
        segmentation: The segmentation the model is trained on (and will run with: the model records it).
        seed: Seed of the forest.
        cache: Folder of rendered frames reused between runs (``None``: render in memory).
    """

    out: Path
    seeds: tuple[int, ...] = tuple(TRAIN_SEEDS)
    recipe: FrameRecipe = field(default_factory=FrameRecipe)
    trees: int = 20
    depth: int = 14
    min_samples_leaf: int = 10
    obstacle_weight: float = 2.0
    channels: tuple[str, ...] = FAST_CHANNELS
    stats: tuple[str, ...] = FAST_STATS
    segmentation: Segmentation = field(default_factory=Segmentation)
    seed: int = 0
    cache: Path | None = None

    def __post_init__(self) -> None:
        if not self.seeds or min(self.seeds) < 0:
            raise InputError("--seeds", "at least one non-negative seed", repr(self.seeds))
        if self.trees < 1 or self.depth < 1 or self.min_samples_leaf < 1:
            raise InputError(None, "trees, depth and min samples per leaf ≥ 1",
                             f"{self.trees}, {self.depth}, {self.min_samples_leaf}")
        r = self.recipe
        if min(r.random_frames, r.obstacle_frames, r.scan_frames) < 0 or not (
                0.0 <= r.obstacle_share <= 1.0 and 0.0 <= r.leafy_share <= 1.0) or not self.obstacle_weight > 0:
            raise InputError(None, "frame counts ≥ 0, shares in [0, 1] and a positive obstacle weight", repr(r))
        feature_names(self.channels, self.stats)


def gather_samples(t: LeafTraining) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float64], int]:
    """Features ``(M, F)``, classes ``(M,)``, weights ``(M,)`` of every training superpixel, and the frame count."""
    xs, ys, ws = [], [], []
    for f in corridor_frames(t.seeds, t.recipe, t.cache):
        feats = frame_features(f.image_bgr, t.segmentation, t.channels, t.stats)
        y, n = superpixel_targets(feats.labels, label_classes(f.labels))
        xs.append(feats.values)
        ys.append(y)
        ws.append(n)
    if not xs:
        raise InputError("--seeds", "seeds with frames to render", "no frames")
    y = np.concatenate(ys)
    w = np.concatenate(ws)
    w = np.where(y == CLASSES.index("obstacle"), w * t.obstacle_weight, w)
    return np.concatenate(xs), y, w / w.mean(), len(xs)


def fit_forest(x: NDArray[np.float32], y: NDArray[np.int64], w: NDArray[np.float64] | None, trees: int, depth: int,
               min_samples_leaf: int = 1, seed: int = 0, max_samples: float | None = None) -> Any:
    """The fitted ``RandomForestClassifier`` (one thread; *max_samples*: the share of the samples each tree's
    bootstrap draws, ``None``: all — lower is faster for big forests)."""
    ensemble, _ = _require()
    if len(np.unique(y)) < 2:
        raise InputError(None, "training superpixels of at least two classes", f"only {CLASSES[int(y[0])]}")
    clf = ensemble.RandomForestClassifier(n_estimators=trees, max_depth=depth, min_samples_leaf=min_samples_leaf,
                                          random_state=seed, n_jobs=1, max_samples=max_samples)
    return clf.fit(x, y, sample_weight=w)


def export_forest(clf: Any, out: Path, info: LeafModelInfo) -> Path:
    """Write *clf* as ONNX (probabilities as a tensor) stamped with *info*, and *info* as JSON beside it."""
    _, skl2onnx = _require()
    onx = skl2onnx.to_onnx(clf, np.zeros((1, len(info.features)), np.float32), options={"zipmap": False})
    entry = onx.metadata_props.add()
    entry.key, entry.value = "rowsight", json.dumps(info.to_json())
    out.parent.mkdir(parents=True, exist_ok=True)
    data = onx.SerializeToString()
    out.write_bytes(data)
    doc = {"model": out.name, "bytes": len(data), **info.to_json()}
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return out


def train_leaf(out: Path, *, seeds: Sequence[int] = TRAIN_SEEDS, trees: int = 20, depth: int = 14,
               recipe: FrameRecipe | None = None, segmentation: Segmentation | None = None,
               channels: Sequence[str] = FAST_CHANNELS, stats: Sequence[str] = FAST_STATS, min_samples_leaf: int = 10,
               obstacle_weight: float = 2.0, seed: int = 0, cache: Path | None = None, max_samples: float | None = None,
               command: str = "") -> dict[str, Any]:
    """Render, fit and export (see the module docstring); returns the metadata written beside the model.

    Args:
        out: The ``.onnx`` model to write (``out.with_suffix(".json")`` gets the metadata).
        seeds: Corridor seeds to train on (default 200–259; keep apart from 0–29 and 100–119).
        trees: Forest size (paper 003: 250, and 5 in its real-time model).
        depth: Tree depth (paper 003: about 50, and 3).
        recipe: Which frames of each seed (default :class:`FrameRecipe`).
        segmentation: The superpixels to train on (default :class:`Segmentation`: scikit-image, 300 at
            160 px; :meth:`Segmentation.paper` is paper 003's); the model records it and runs with it.
        channels: Feature channels.
        stats: Feature statistics.
        min_samples_leaf: Smallest superpixel count in a tree leaf (larger: a smaller model; the defaults give
            ~3 MB for the scikit-image segmentation; the shipped Fast-SLIC model uses 16 trees and 24).
        obstacle_weight: Weight factor of obstacle superpixels.
        seed: Seed of the forest.
        cache: Folder of rendered frames reused between runs.
        max_samples: Share of the samples each tree's bootstrap draws (``None``: all; lower trains big forests
            faster).
        command: The command line, recorded in the provenance.

    Raises:
        InputError: Bad options.
        RowsightError: scikit-learn or skl2onnx (the ``train`` extra) is not installed.
    """
    from rowsight import __version__

    _require()
    t = LeafTraining(Path(out), tuple(int(s) for s in seeds), recipe or FrameRecipe(), trees, depth,
                     min_samples_leaf, obstacle_weight, tuple(channels), tuple(stats),
                     segmentation or Segmentation(), seed, cache)
    t0 = time.time()
    x, y, w, frames = gather_samples(t)
    t1 = time.time()
    clf = fit_forest(x, y, w, t.trees, t.depth, t.min_samples_leaf, t.seed, max_samples)
    fitted = time.time()
    trained_with = asdict(t.segmentation)
    share = np.bincount(y, weights=w, minlength=len(CLASSES)) / w.sum()
    provenance = {
        "command": command, "rowsight": __version__, "python": platform.python_version(),
        "data": {"simulator": "rowsight.sim.corridor", "seeds": format_seeds(t.seeds), "frames": frames,
                 "recipe": asdict(t.recipe), "superpixels": len(y),
                 "class_weight_share": {c: round(float(v), 4) for c, v in zip(CLASSES, share, strict=True)}},
        "label_mapping": {"sky": "sky", "soil": "ground", "stalk": "leaf", "leaf": "leaf", "weed": "leaf",
                          "obstacle": "obstacle"},
        "config": {"trees": t.trees, "depth": t.depth, "min_samples_leaf": t.min_samples_leaf,
                   "obstacle_weight": t.obstacle_weight, "seed": t.seed, "max_samples": max_samples},
        "train_accuracy_weighted": round(float(np.average(clf.predict(x) == y, weights=w)), 4),
        "render_features_seconds": round(t1 - t0, 1), "fit_seconds": round(fitted - t1, 1),
    }
    info = LeafModelInfo(tuple(CLASSES[int(c)] for c in clf.classes_), t.channels, t.stats,
                         feature_names(t.channels, t.stats), trained_with, provenance)
    export_forest(clf, t.out, info)
    return dict(json.loads(t.out.with_suffix(".json").read_text()))


__all__ = [
    "LEAFY_RATE",
    "SIM_LABEL_CLASS",
    "TRAIN_SEEDS",
    "FrameRecipe",
    "LeafTraining",
    "RenderedFrame",
    "corridor_frames",
    "export_forest",
    "fit_forest",
    "gather_samples",
    "label_classes",
    "obstacle_poses",
    "sample_poses",
    "scan_poses",
    "superpixel_targets",
    "train_leaf",
]
