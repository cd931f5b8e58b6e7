"""``rowsight train corridor-seg``: the corridor segmenter, a tiny fully-convolutional network (PyTorch → ONNX).

Data: frames rendered by the under-canopy corridor simulator (:mod:`rowsight.sim.corridor`) of many seeds, each
its own look (textures, leaf shapes, light, crop stage, camera height and pitch), at poses along the seed's
driven weaving path (:func:`rowsight.sim.corridor.drive`, with its pitch and roll vibration) — mostly inside the
rows, some before the entrance and after the exit. Keep the training seeds disjoint from the seeds the bench
reports on (0–29) and tunes on (100–119); the default is 200–259. Rendered frames are cached (``cache``) as the
network's input (the 640×480 render reduced to :data:`INPUT_SIZE` with ``INTER_AREA``, exactly as the detector
reduces its input) and the simulator's labels at full resolution.

Targets: per output pixel (:data:`OUTPUT_SIZE`, a quarter of the render each way) the *share* of each label
(:data:`~rowsight.nav.corridor_seg.CLASSES`) among the 4×4 render pixels it covers, so thin stalks keep their
weight; the loss is the cross-entropy against those shares, the stalk class weighted up (``stalk_weight``).

Hard negatives (``hard_negatives``, optional): the frames of obstacle-free corridors that a given obstruction network
wrongly calls "blocked" on the driven path (:func:`hard_negative_frames`), added to the training set so that the
next network learns its predecessor's false stops. One round, mined with the shipped network in seeds 500-699,
halved the closed loop's false "blocked" calls on tuning seeds 100-104 (198 → 98 over 500 m; interventions
3 → 0) but the network then saw a lodged stalk later and drove into it on tuning seed 102 (9 of 10 obstacles
stopped for, against 10 of 10): it was not shipped.

Augmentation (every sample, every epoch), so the network does not learn one look: per-channel gains, brightness,
contrast and gamma, a random colour mix, Gaussian noise, an occasional blur and a horizontal mirror.

The network (:func:`build_segmenter`): strided 3×3 convolutions to 1/16 of the input, dilated convolutions there
for context, and a decoder that adds back the skip features at 1/8, 1/4 and 1/2 (the output); about 60 k
parameters. Exported with ``torch.onnx`` (opset 17) with its metadata; a JSON of the same metadata goes beside it.
``torch`` is needed for training only (the ``train`` extra); running the model needs ONNX Runtime only.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import ConfigError
from rowsight.nav.corridor_seg import CLASSES, INPUT_SIZE, OUTPUT_SIZE
from rowsight.train.cropweed import format_seeds
from rowsight.train.leaf import FrameRecipe, corridor_frames
from rowsight.train.model import require_torch

#: Default training seeds (disjoint from the bench's report seeds 0–29 and tuning seeds 100–119).
TRAIN_SEEDS = range(200, 260)
#: Default cache of rendered training frames.
CACHE = Path("/tmp/rowsight_corridor_seg")


def _frame_indices(rng: np.random.Generator, truth_in_row: NDArray[np.bool_], n: int) -> list[int]:
    """*n* frame indices of a driven path: about 85 % inside the rows, the rest anywhere."""
    inside = np.flatnonzero(truth_in_row)
    n_in = min(len(inside), round(0.85 * n))
    pick = list(rng.choice(inside, n_in, replace=False)) if n_in else []
    rest = np.setdiff1d(np.arange(len(truth_in_row)), pick)
    pick += list(rng.choice(rest, min(len(rest), n - n_in), replace=False))
    return sorted(int(i) for i in pick)


def _save_pair(folder: Path, name: str, image_bgr: NDArray[np.uint8], labels: NDArray[np.uint8],
               full: bool = False) -> tuple[Path, Path]:
    """Write a rendered frame as the network's input (reduced to :data:`INPUT_SIZE` with ``INTER_AREA``, or at
    full resolution when *full*) and its full-resolution labels; returns ``(input png, labels png)``."""
    a, b = folder / f"{name}.png", folder / f"{name}_labels.png"
    cv2.imwrite(str(a), image_bgr if full else cv2.resize(image_bgr, INPUT_SIZE, interpolation=cv2.INTER_AREA))
    cv2.imwrite(str(b), labels)
    return a, b


def render_frames(seeds: Sequence[int], frames_per_seed: int, cache: Path = CACHE,
                  distance_m: float = 60.0, full: bool = False) -> list[tuple[Path, Path]]:
    """Render (or find in *cache*) *frames_per_seed* frames of each seed; returns ``(input png, labels png)``
    (the input at full resolution when *full*)."""
    from rowsight.sim.corridor import CorridorWorld, drive

    out = []
    for seed in seeds:
        folder = Path(cache) / f"seed{seed}_n{frames_per_seed}{'_full' if full else ''}"
        done = folder / "done.json"
        if done.is_file():
            names = json.loads(done.read_text())
            out += [(folder / f"{i:05d}.png", folder / f"{i:05d}_labels.png") for i in names]
            continue
        folder.mkdir(parents=True, exist_ok=True)
        world = CorridorWorld.generate(seed)
        path = drive(world, distance_m=distance_m)
        in_row = np.array([world.truth(p).in_row for p in path.poses])
        idx = _frame_indices(np.random.default_rng([seed, 51]), in_row, frames_per_seed)
        for i in idx:
            f = world.render(path.poses[i], float(path.pitch_rad[i]), float(path.roll_rad[i]), noise_index=i)
            out.append(_save_pair(folder, f"{i:05d}", f.image_bgr, f.labels, full))
        done.write_text(json.dumps(idx))
    return out


def obstruction_frames(seeds: Sequence[int], cache: Path = CACHE, recipe: FrameRecipe | None = None,
                       leaf_cache: Path | None = None, full: bool = False) -> list[tuple[Path, Path]]:
    """The leaf-obstruction frames of *seeds* (:class:`rowsight.train.leaf.FrameRecipe`: random poses, poses
    before the blocking obstacle, drives past hanging leaves) as ``(input png, labels png)`` pairs in *cache*.

    Args:
        seeds: Corridor seeds.
        cache: Folder of the network's inputs (the frame reduced to :data:`INPUT_SIZE`) and full labels.
        recipe: Which frames (default ``FrameRecipe()``: the forest's training frames).
        leaf_cache: The forest trainer's full-resolution frame cache to render into or reuse (``None``: render
            in memory).
        full: Keep the inputs at full resolution (multi-scale training) instead of :data:`INPUT_SIZE`.
    """
    recipe = recipe or FrameRecipe()
    out: list[tuple[Path, Path]] = []
    for sd in seeds:
        folder = Path(cache) / f"obstruction_seed{int(sd)}_{recipe.key()}{'_full' if full else ''}"
        done = folder / "done.json"
        if done.is_file():
            n = int(json.loads(done.read_text())["frames"])
            out += [(folder / f"{i:03d}.png", folder / f"{i:03d}_labels.png") for i in range(n)]
            continue
        folder.mkdir(parents=True, exist_ok=True)
        frames = list(corridor_frames([int(sd)], recipe, leaf_cache))
        out += [_save_pair(folder, f"{i:03d}", f.image_bgr, f.labels, full) for i, f in enumerate(frames)]
        done.write_text(json.dumps({"frames": len(frames), "kinds": [f.kind for f in frames]}))
    return out


def _file_sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def hard_negative_frames(seeds: Sequence[int], model: Path, cache: Path = CACHE, scan: int = 48, keep: int = 8,
                         distance_m: float = 60.0, full: bool = False) -> list[tuple[Path, Path]]:
    """Frames of the driven path through obstacle-free corridors that *model* wrongly calls "blocked".

    Each seed's corridor (the simulator's defaults, as the closed loop drives it: no obstacle) is driven as in
    :func:`render_frames`; *scan* poses inside the rows, evenly spaced, are rendered and run through the
    ``segnet`` obstruction detector with *model* and the world's camera. A frame is kept when the detector says
    "blocked" while the same rule applied to the rendered labels does not (leaves hanging across the corridor,
    the far band where the rows' leaves meet): at most *keep* per seed, evenly spread over the hits. Training
    on them teaches the next network the false stops of this one (hard-negative mining); the mining model's
    SHA-256 is part of the cache key and of the trained model's provenance.

    Args:
        seeds: Corridor seeds (training seeds: keep them off the bench's).
        model: The obstruction network to mine with (e.g. the shipped ``obstruction_seg.onnx``).
        cache: Folder of the network's inputs and full labels.
        scan: Poses examined per seed; more finds more hits (the render costs about 30 ms each).
        keep: Frames kept per seed at most; more weights the hard negatives more.
        distance_m: Length of the driven path.
        full: Keep the inputs at full resolution (multi-scale training).

    Returns:
        ``(input png, labels png)`` pairs.
    """
    from rowsight.nav.obstruction import corridor_roi, decide
    from rowsight.nav.obstruction_seg import SegObstructionDetector
    from rowsight.sim.corridor import CorridorWorld, drive
    from rowsight.train.leaf import label_classes

    sha = _file_sha256(Path(model))
    det = SegObstructionDetector(model)
    out: list[tuple[Path, Path]] = []
    for seed in seeds:
        folder = Path(cache) / f"hardneg_seed{int(seed)}_{sha[:12]}_n{scan}k{keep}{'_full' if full else ''}"
        done = folder / "done.json"
        if done.is_file():
            names = json.loads(done.read_text())["kept"]
            out += [(folder / f"{i:05d}.png", folder / f"{i:05d}_labels.png") for i in names]
            continue
        folder.mkdir(parents=True, exist_ok=True)
        world = CorridorWorld.generate(int(seed))
        path = drive(world, distance_m=distance_m)
        inside = np.flatnonzero([world.truth(p).in_row for p in path.poses])
        hits = []
        for i in inside[np.linspace(0, len(inside) - 1, min(scan, len(inside))).astype(int)] if len(inside) else []:
            f = world.render(path.poses[i], float(path.pitch_rad[i]), float(path.roll_rad[i]), noise_index=int(i))
            said = det.detect(f.image_bgr, world.camera)
            if said.decision != "blocked":
                continue
            truth = label_classes(f.labels)
            roi = corridor_roi(truth.shape, det.config, world.camera)
            if decide(truth, np.ones(truth.shape, np.float32), roi, said.image_size, det.config).decision == "blocked":
                continue
            hits.append((int(i), f))
        if len(hits) > keep:  # spread over the hits
            hits_kept = [hits[j] for j in np.unique(np.round(np.linspace(0, len(hits) - 1, keep)).astype(int))]
        else:
            hits_kept = hits
        for i, f in hits_kept:
            out.append(_save_pair(folder, f"{i:05d}", f.image_bgr, f.labels, full))
        done.write_text(json.dumps({"kept": [i for i, _ in hits_kept], "hits": [i for i, _ in hits],
                                    "scanned": int(min(scan, len(inside))), "model_sha256": sha}))
    return out


def label_shares(labels: NDArray[np.uint8], size: tuple[int, int] = OUTPUT_SIZE) -> NDArray[np.float32]:
    """``(C, h, w)`` share of each class among the label pixels each output pixel covers (area average)."""
    # one plane at a time: OpenCV's area resampling takes at most 4 channels at a non-integer scale
    return np.stack([cv2.resize((labels == c).astype(np.float32), size, interpolation=cv2.INTER_AREA)
                     for c in range(len(CLASSES))])


def load_frames(pairs: Sequence[tuple[Path, Path]], input_size: tuple[int, int] | None = None
                ) -> tuple[NDArray[np.uint8], NDArray[np.float16]]:
    """Inputs ``(N, H, W, 3)`` uint8 BGR and targets ``(N, C, H / 2, W / 2)`` float16 shares.

    Args:
        pairs: ``(input png, labels png)`` pairs.
        input_size: ``(W, H)`` the inputs are reduced to (``INTER_AREA``); ``None`` keeps them as stored.
    """
    def image(path: Path) -> NDArray[np.uint8]:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if input_size is not None and img.shape[1::-1] != tuple(input_size):
            img = cv2.resize(img, tuple(input_size), interpolation=cv2.INTER_AREA)
        return img

    imgs = np.stack([image(a) for a, _ in pairs])
    size = (imgs.shape[2] // 2, imgs.shape[1] // 2)
    tgts = np.stack([label_shares(cv2.imread(str(b), cv2.IMREAD_UNCHANGED), size)
                     for _, b in pairs]).astype(np.float16)
    return imgs, tgts


#: Input crop ``(height, width)`` trained on (multiples of 16; the network is fully convolutional).
CROP = (144, 192)


def augment(img: NDArray[np.uint8], tgt: NDArray[np.float32], rng: np.random.Generator,
            crop: tuple[int, int] | None = CROP, width_px: int | None = None
            ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """One randomly cropped, re-lit, re-coloured, noised (maybe blurred, mirrored) copy: ``(3, h, w)`` float
    0–255 and its ``(C, h / 2, w / 2)`` targets; reduced first to *width_px* wide (same aspect, ``INTER_AREA``,
    the targets with it) when given."""
    if width_px is not None and width_px != img.shape[1]:
        h = 2 * round(img.shape[0] * width_px / img.shape[1] / 2)
        img = cv2.resize(img, (width_px, h), interpolation=cv2.INTER_AREA)
        tgt = np.stack([cv2.resize(c, (width_px // 2, h // 2), interpolation=cv2.INTER_AREA) for c in tgt])
    if crop is not None:
        ch, cw = crop
        y0 = 2 * int(rng.integers(0, (img.shape[0] - ch) // 2 + 1))
        x0 = 2 * int(rng.integers(0, (img.shape[1] - cw) // 2 + 1))
        img = img[y0:y0 + ch, x0:x0 + cw]
        tgt = tgt[:, y0 // 2:(y0 + ch) // 2, x0 // 2:(x0 + cw) // 2]
    x = img.astype(np.float32) / 255.0
    if rng.random() < 0.2:
        k = int(rng.choice([3, 5]))
        x = cv2.GaussianBlur(x, (k, k), 0)
    mix = np.eye(3, dtype=np.float32) + rng.normal(0.0, 0.08, (3, 3)).astype(np.float32)
    x = x @ mix.T
    x *= rng.uniform(0.75, 1.3, 3).astype(np.float32) * rng.uniform(0.55, 1.5)
    mean = x.mean()
    x = (x - mean) * rng.uniform(0.7, 1.3) + mean
    x = np.clip(x, 0.0, 1.0) ** rng.uniform(0.7, 1.4)
    x += rng.normal(0.0, rng.uniform(0.0, 0.03), x.shape).astype(np.float32)
    x = np.clip(x, 0.0, 1.0) * 255.0
    t = tgt
    if rng.random() < 0.5:
        x, t = x[:, ::-1], t[:, :, ::-1]
    return np.ascontiguousarray(x.transpose(2, 0, 1)), np.ascontiguousarray(t, dtype=np.float32)


def build_segmenter(width: int = 12) -> Any:
    """A new, randomly initialised segmenter (``torch.nn.Module``).

    ``forward`` takes ``(B, 3, H, W)`` float BGR 0–255 (``H``, ``W`` multiples of 16) and returns the class
    logits ``(B, C, H / 2, W / 2)``. *width* scales every stage's channels (×1, ×1.5, ×2, ×3); wider is more
    accurate and slower (about ``width²``).
    """
    torch = require_torch()
    nn = torch.nn
    c1, c2, c3, c4 = width, width * 3 // 2, width * 2, width * 3

    def conv(a: int, b: int, s: int = 1, d: int = 1) -> Any:
        return nn.Sequential(nn.Conv2d(a, b, 3, s, d, dilation=d, bias=False), nn.BatchNorm2d(b), nn.ReLU(inplace=True))

    def proj(a: int, b: int) -> Any:
        return nn.Sequential(nn.Conv2d(a, b, 1, bias=False), nn.BatchNorm2d(b))

    class Net(nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.e1 = conv(3, c1, 2)  # 1/2
            self.e2 = nn.Sequential(conv(c1, c2, 2), conv(c2, c2))  # 1/4
            self.e3 = nn.Sequential(conv(c2, c3, 2), conv(c3, c3))  # 1/8
            self.e4 = nn.Sequential(conv(c3, c4, 2), conv(c4, c4, d=2), conv(c4, c4, d=4))  # 1/16
            self.s3, self.s2, self.s1 = proj(c3, c3), proj(c2, c2), proj(c1, c1)
            self.u4, self.u3, self.u2 = proj(c4, c3), proj(c3, c2), proj(c2, c1)
            self.d3, self.d2, self.d1 = conv(c3, c3), conv(c2, c2), conv(c1, c1)
            self.head = nn.Conv2d(c1, len(CLASSES), 1)

        def forward(self, x: Any) -> Any:
            f = nn.functional
            x = x * (1.0 / 127.5) - 1.0
            x1 = self.e1(x)
            x2 = self.e2(x1)
            x3 = self.e3(x2)
            x4 = self.e4(x3)
            y = self.d3(torch.relu(self.s3(x3) + f.interpolate(self.u4(x4), scale_factor=2.0, mode="nearest")))
            y = self.d2(torch.relu(self.s2(x2) + f.interpolate(self.u3(y), scale_factor=2.0, mode="nearest")))
            y = self.d1(torch.relu(self.s1(x1) + f.interpolate(self.u2(y), scale_factor=2.0, mode="nearest")))
            return self.head(y)

    return Net()


def _epoch(net: Any, opt: Any, sched: Any, imgs: NDArray, tgts: NDArray, rng: np.random.Generator,
           batch: int, class_w: Any, input_widths: tuple[int, int] | None = None) -> float:
    torch = require_torch()
    net.train()
    order = rng.permutation(len(imgs))
    total, n = 0.0, 0

    def width() -> int | None:
        return None if input_widths is None else 2 * int(rng.integers(input_widths[0] // 2, input_widths[1] // 2 + 1))

    for k in range(0, len(order) - batch + 1, batch):
        xs, ts = zip(*(augment(imgs[i], tgts[i].astype(np.float32), rng, width_px=width())
                       for i in order[k:k + batch]), strict=True)
        x, t = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ts))
        logp = torch.log_softmax(net(x), dim=1)
        loss = -(t * logp * class_w[None, :, None, None]).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        total, n = total + loss.item(), n + 1
    return total / max(1, n)


def pixel_accuracy(net: Any, imgs: NDArray, tgts: NDArray) -> dict[str, float]:
    """Accuracy against the majority label of each output pixel, and the stalk class's recall and precision."""
    torch = require_torch()
    net.eval()
    hit = tot = s_tp = s_true = s_pred = 0
    with torch.no_grad():
        for k in range(0, len(imgs), 8):
            x = imgs[k:k + 8].astype(np.float32).transpose(0, 3, 1, 2)
            h = x.shape[2]
            x = np.pad(x, ((0, 0), (0, 0), (0, (-h) % 16), (0, 0)), mode="edge")  # as the segmenter pads
            pred = net(torch.from_numpy(np.ascontiguousarray(x))).argmax(1).numpy()[:, :h // 2]
            truth = tgts[k:k + 8].astype(np.float32).argmax(1)
            hit += int((pred == truth).sum())
            tot += truth.size
            s_tp += int(((pred == 2) & (truth == 2)).sum())
            s_true += int((truth == 2).sum())
            s_pred += int((pred == 2).sum())
    return {"pixel_accuracy": hit / max(1, tot), "stalk_recall": s_tp / max(1, s_true),
            "stalk_precision": s_tp / max(1, s_pred)}


def export_segmenter(net: Any, out: Path, provenance: dict[str, Any],
                     input_size: tuple[int, int] = INPUT_SIZE) -> Path:
    """Write *net* as ONNX (input ``image`` ``(1, 3, H, W)`` float BGR 0–255, output ``logits``) with metadata,
    and the metadata as JSON beside it (``.json``); *input_size* ``(W, H)`` is the size it runs at by default."""
    torch = require_torch()
    import onnx

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    net.eval()
    w, h = INPUT_SIZE
    tmp = out.with_suffix(".tmp.onnx")
    with warnings.catch_warnings():  # the TorchScript exporter's deprecation notice
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(net, (torch.zeros(1, 3, h, w),), str(tmp), input_names=["image"],
                          output_names=["logits"], opset_version=17, dynamo=False,
                          dynamic_axes={"image": {2: "height", 3: "width"}, "logits": {2: "h", 3: "w"}})
    m = onnx.load(str(tmp))
    meta = {"classes": list(CLASSES), "input_size": list(input_size),
            "output_size": [input_size[0] // 2, input_size[1] // 2],
            "input": "BGR float 0-255, the frame reduced with INTER_AREA", **provenance}
    del m.metadata_props[:]
    m.metadata_props.add(key="rowsight", value=json.dumps(meta, sort_keys=True))
    onnx.save(m, str(out))
    tmp.unlink(missing_ok=True)
    meta["bytes"] = out.stat().st_size
    out.with_suffix(".json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return out


def _run_size(input_widths: tuple[int, int]) -> tuple[int, int]:
    """``(W, H)`` a multi-scale model runs at by default: the middle of *input_widths*, to 16 px."""
    w = 16 * round((input_widths[0] + input_widths[1]) / 2 / 16)
    return w, 2 * round(INPUT_SIZE[1] * w / INPUT_SIZE[0] / 2)


#: Frames of the extra obstacle seeds (``obstacle_seeds``): every seed has an obstacle, 8 poses before it.
OBSTACLE_RECIPE = FrameRecipe(random_frames=2, obstacle_frames=8, scan_frames=0, obstacle_share=1.0)


def train_corridor_seg(out: Path, *, seeds: Sequence[int] = TRAIN_SEEDS, epochs: int = 36,
                       frames_per_seed: int = 8, val_seeds: Sequence[int] | None = None, batch: int = 8,
                       lr: float = 4e-3, width: int = 12,
                       stalk_weight: float = 2.0, cache: Path = CACHE, threads: int = 1, seed: int = 0,
                       with_obstruction_frames: bool = False, obstacle_weight: float = 1.0,
                       obstacle_seeds: Sequence[int] = (), leaf_cache: Path | None = None,
                       input_widths: tuple[int, int] | None = None, hard_negatives: Path | None = None,
                       hard_negative_keep: int = 8, hard_negative_seeds: Sequence[int] | None = None,
                       command: str | None = None) -> dict:
    """Render (cached), train and export the corridor segmenter; returns what was done and measured.

    Args:
        out: The ``.onnx`` file to write (and ``.json`` beside it).
        seeds: Simulator seeds to train on (keep them off the bench's 0–29 and 100–119).
        epochs: Passes over the frames (each a fresh augmentation).
        frames_per_seed: Frames rendered per seed.
        val_seeds: Seeds whose frames are held out to measure pixel accuracy (``None``: none).
        batch: Frames per optimiser step.
        lr: Peak learning rate of the one-cycle schedule (AdamW).
        width: Channels of the network's first stage (see :func:`build_segmenter`).
        stalk_weight: Loss weight of the stalk class (the others 1); raising it finds more faint stalks and
            more false ones.
        cache: Folder of rendered frames.
        threads: PyTorch threads.
        seed: Seed of the initialisation, the order and the augmentation.
        with_obstruction_frames: Also train on the leaf-obstruction frames of the same seeds
            (:func:`obstruction_frames`: poses before obstacles, leaves over the lens), which the driven path
            rarely shows; the obstruction detector's model (``segnet``) is trained so.
        obstacle_weight: Loss weight of the obstacle class (rare, and missing one is the costly error).
        obstacle_seeds: More seeds, each drawn with an obstacle (a crate or a stalk lodged across the
            corridor: :data:`OBSTACLE_RECIPE`), whose frames before it are added: a thin lodged stalk is
            otherwise seen too rarely to be learnt.
        leaf_cache: The forest trainer's frame cache to reuse for those frames (``None``: render them).
        input_widths: ``(min, max)`` input widths, px, to train at (multi-scale): the frames are kept at full
            resolution and each sample is reduced to a width drawn between them, so that the network runs
            at any width between (and wider resolves the thin far soil between stalks). The model then runs at
            the middle width (rounded to 16 px) by default (its metadata's ``input_size``). ``None``: every
            frame at :data:`INPUT_SIZE`.
        hard_negatives: An obstruction network whose false "blocked" calls on the driven paths of
            *hard_negative_seeds* are added as frames (:func:`hard_negative_frames`); ``None``: none.
        hard_negative_keep: At most this many such frames per seed.
        hard_negative_seeds: The corridors to mine them in (``None``: *seeds*). Fresh seeds find more: the
            network has not seen those corridors.
        command: The command line that trained it (recorded in the model's metadata).

    Returns:
        ``{"out", "seeds", "frames", "epochs", "seconds", "loss", "parameters", "validation": {...}}``.
    """
    torch = require_torch()
    torch.set_num_threads(int(threads))
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    full = input_widths is not None
    if full:
        from rowsight.sim.corridor import CorridorConfig

        frame_w = CorridorConfig().width_px  # the frames are rendered at the corridor's default size
        if not CROP[1] <= input_widths[0] <= input_widths[1] <= frame_w:
            raise ConfigError(f"input_widths: expected (min, max) px with {CROP[1]} <= min <= max <= {frame_w} "
                              f"(the rendered frames' width), got {input_widths!r}")
    run_size = INPUT_SIZE if not full else _run_size(input_widths)
    pairs = render_frames(list(seeds), frames_per_seed, cache, full=full)
    if with_obstruction_frames:
        pairs += obstruction_frames(list(seeds), cache, leaf_cache=leaf_cache, full=full)
    if len(obstacle_seeds):
        pairs += obstruction_frames(list(obstacle_seeds), cache, OBSTACLE_RECIPE, full=full)
    mine = list(seeds if hard_negative_seeds is None else hard_negative_seeds)
    hard_meta: dict[str, Any] = {}
    if hard_negatives is not None:
        hard = hard_negative_frames(mine, Path(hard_negatives), cache, keep=hard_negative_keep, full=full)
        pairs += hard
        hard_meta = {"hard_negatives": {"model_sha256": _file_sha256(Path(hard_negatives)), "frames": len(hard),
                                        "keep_per_seed": hard_negative_keep,
                                        "seeds": format_seeds(mine, one_as_range=True)}}
    imgs, tgts = load_frames(pairs)
    t_data = time.perf_counter() - t0
    net = build_segmenter(width)
    steps = max(1, epochs * (len(imgs) // batch))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.15)
    class_w = torch.ones(len(CLASSES))
    class_w[CLASSES.index("stalk")] = stalk_weight
    class_w[CLASSES.index("obstacle")] = obstacle_weight
    rng = np.random.default_rng(seed)
    losses = [_epoch(net, opt, sched, imgs, tgts, rng, batch, class_w, input_widths) for _ in range(epochs)]
    n_par = int(sum(p.numel() for p in net.parameters()))

    def provenance(val: dict[str, float], seconds: float) -> dict[str, Any]:
        return {"seeds": format_seeds(seeds, one_as_range=True),
                "frames": len(imgs), "epochs": epochs, "width": width, "stalk_weight": stalk_weight, "lr": lr,
                "obstruction_frames": bool(with_obstruction_frames), "obstacle_weight": obstacle_weight,
                "obstacle_seeds": format_seeds(obstacle_seeds, one_as_range=True),
                **({"input_widths": list(input_widths)} if full else {}),
                **hard_meta,
                **({"command": command} if command else {}),
                "batch": batch, "parameters": n_par, "final_loss": round(losses[-1], 4),
                "validation": {k: round(v, 4) for k, v in val.items()}, "train_seconds": round(seconds, 1),
                "torch": str(torch.__version__)}

    # written before the validation too: a failure there must not lose the trained network
    export_segmenter(net, Path(out), provenance({}, time.perf_counter() - t0), run_size)
    val: dict[str, float] = {}
    if val_seeds is not None:
        vi, vt = load_frames(render_frames(list(val_seeds), 4, cache, full=full), run_size)
        val = pixel_accuracy(net, vi, vt)
    seconds = time.perf_counter() - t0
    prov = provenance(val, seconds)
    export_segmenter(net, Path(out), prov, run_size)
    return {"out": str(out), "seeds": prov["seeds"], "frames": len(imgs), "epochs": epochs,
            "seconds": seconds, "data_seconds": t_data, "loss": losses, "parameters": n_par, "validation": val,
            "loss_per_epoch": [round(v, 4) for v in losses], "lr_final": float(sched.get_last_lr()[0]),
            "ok": math.isfinite(losses[-1])}


__all__ = ["CACHE", "OBSTACLE_RECIPE", "TRAIN_SEEDS", "augment", "build_segmenter", "export_segmenter",
           "hard_negative_frames", "label_shares",
           "load_frames", "obstruction_frames", "pixel_accuracy", "render_frames", "train_corridor_seg"]
