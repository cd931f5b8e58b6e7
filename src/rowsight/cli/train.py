"""``rowsight train``: train the models rowsight ships (PyTorch: the ``train`` extra)."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from rowsight.core.errors import InputError

train_app = typer.Typer(help="Train the models rowsight ships (needs the train extra: PyTorch).",
                        no_args_is_help=True)


@train_app.command("detector")
def detector(
    out: Annotated[Path, typer.Option("--out", help="The .onnx model to write (YOLOv8 layout).")],
    cwfid: Annotated[Path | None, typer.Option(help="CWFID folder (images/, masks/, annotations/).")] = None,
    skopje: Annotated[Path | None, typer.Option(help="Skopje carrot folder (images/, labels/).")] = None,
    sim_images: Annotated[int, typer.Option(help="Simulator images, one per random look.")] = 120,
    sim_seed: Annotated[int, typer.Option(help="First simulator look seed.")] = 1000,
    folds: Annotated[int, typer.Option(help="Cross-validation folds of the real sets (round robin by name).")] = 2,
    hold_out_fold: Annotated[int, typer.Option(help="The fold left out of training; -1: none (train on all).")] = 0,
    iterations: Annotated[int, typer.Option(help="Optimiser steps.")] = 1500,
    batch: Annotated[int, typer.Option(help="Crops per step.")] = 16,
    crop_px: Annotated[int, typer.Option(help="Training crop side (multiple of 32).")] = 256,
    input_px: Annotated[int, typer.Option(help="Exported model's input side (multiple of 32).")] = 640,
    width: Annotated[int, typer.Option(help="Network width (channels of the first stage).")] = 32,
    seed: Annotated[int, typer.Option(help="Seed of initialisation, sampling and augmentation.")] = 0,
    threads: Annotated[int, typer.Option(help="PyTorch CPU threads.")] = 2,
    dataset: Annotated[Path | None, typer.Option(help="Your labelled images: a YOLO dataset folder or a COCO .json "
                                                      "(rowsight labels convert makes either); with --sim-images 0 "
                                                      "the model gets its class names.")] = None,
    dataset_images: Annotated[Path | None, typer.Option(help="The COCO dataset's images (default: the .json's "
                                                             "folder).")] = None,
) -> None:
    """Train the plant detector on the simulator (and CWFID / Skopje / your --dataset when given); write ONNX."""
    from rowsight.cli.progress import progress_bar
    from rowsight.train.command import DetectorTraining, train_detector, training_config

    cfg = training_config(iterations, batch, crop_px, seed, threads, width, input_px)
    job = DetectorTraining(out, sim_images, sim_seed, cwfid, skopje, folds,
                           None if hold_out_fold < 0 else hold_out_fold, input_px, cfg, dataset, dataset_images)
    command = "rowsight " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with progress_bar("training") as progress:
        path = train_detector(job, command, lambda i, n, _loss: progress(i, n))
    typer.echo(f"wrote {path}")


@train_app.command("crop-classifier")
def crop_classifier(
    out: Annotated[Path, typer.Option("--out", help="The .onnx classifier to write.")],
    cwfid: Annotated[Path | None, typer.Option(help="CWFID folder (images/, masks/, annotations/).")] = None,
    skopje: Annotated[Path | None, typer.Option(help="Skopje carrot folder (images/, labels/).")] = None,
    folds: Annotated[int, typer.Option(help="Cross-validation folds of the real sets (round robin by name).")] = 2,
    hold_out_fold: Annotated[int, typer.Option(help="The fold left out of training; -1: none (train on all).")] = 0,
    jitter_copies: Annotated[int, typer.Option(help="Jittered copies of each plant's box.")] = 2,
    max_iter: Annotated[int, typer.Option(help="Boosting iterations.")] = 200,
    max_depth: Annotated[int, typer.Option(help="Depth of each tree.")] = 4,
    seed: Annotated[int, typer.Option(help="Seed of the jitter and the trees.")] = 0,
    sim_weeding: Annotated[str | None, typer.Option(
        help="Simulated weeding scene seeds to train on, e.g. 1000-1039 (keep them apart from report seeds).")] = None,
    crop: Annotated[str, typer.Option(help="The crop the classifier names (carrot for CWFID/Skopje, lettuce for "
                                           "the weeding simulator).")] = "carrot",
) -> None:
    """Train the crop-versus-weed classifier on CWFID / Skopje plants or simulated weeding scenes; write ONNX."""
    from rowsight.train.cropweed import CropClassifierTraining, parse_seeds, train_crop_classifier

    seeds = parse_seeds(sim_weeding) if sim_weeding is not None else ()
    job = CropClassifierTraining(out, cwfid, skopje, folds, None if hold_out_fold < 0 else hold_out_fold,
                                 jitter_copies, max_iter, max_depth, seed=seed, sim_weeding=seeds, crop=crop)
    command = "rowsight " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    typer.echo(f"wrote {train_crop_classifier(job, command)}")


@train_app.command("leaf")
def leaf(
    out: Annotated[Path, typer.Option("--out", help="The .onnx leaf-obstruction classifier to write (a .json of "
                                                    "its provenance beside it).")],
    seeds: Annotated[str, typer.Option(help="Simulated corridor seeds to train on (keep apart from the report "
                                            "seeds 0-29 and the tuning seeds 100-119).")] = "200-259",
    trees: Annotated[int, typer.Option(help="Forest size (paper 003: 250; its real-time model 5).")] = 20,
    depth: Annotated[int, typer.Option(help="Tree depth (paper 003: 50; its real-time model 3).")] = 14,
    min_samples_leaf: Annotated[int, typer.Option(help="Smallest superpixel count in a tree leaf (larger: a "
                                                       "smaller model).")] = 10,
    segmentation: Annotated[str, typer.Option(help="skimage (any install), fast_slic (needs fast-slic) or paper "
                                                   "(Fast-SLIC 1,100 segments, compactness 15).")] = "skimage",
    cache: Annotated[Path | None, typer.Option(help="Folder of rendered frames reused between runs.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the forest.")] = 0,
) -> None:
    """Train paper 003's leaf / ground / sky (+ obstacle) superpixel forest on simulated corridors; write ONNX.

    The shipped models: rowsight train leaf --out src/rowsight/models/leaf_rf.onnx, and
    rowsight train leaf --out src/rowsight/models/leaf_rf_fastslic.onnx --segmentation fast_slic --trees 16
    --min-samples-leaf 24
    """
    from rowsight.nav.obstruction_features import Segmentation
    from rowsight.train.cropweed import parse_seeds
    from rowsight.train.leaf import train_leaf

    command = "rowsight " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    meta = train_leaf(out, seeds=parse_seeds(seeds, "--seeds"), trees=trees, depth=depth,
                      min_samples_leaf=min_samples_leaf, segmentation=Segmentation.preset(segmentation),
                      cache=cache, seed=seed, command=command)
    typer.echo(f"wrote {out} ({meta.get('bytes', 0) / 1e6:.1f} MB)")


@train_app.command("radius")
def radius(
    out: Annotated[Path, typer.Option("--out", help="The .onnx radius model to write (a .json of its provenance "
                                                    "and cross-validated errors beside it).")],
    seeds: Annotated[str, typer.Option(help="Simulated strips seeds (not the benches' 0-29 or 100-119).")]
    = "300-539",
    work: Annotated[Path, typer.Option(help="Folder of the simulated scenes (reused when there).")]
    = Path("runs/radius_scenes"),
    frames: Annotated[int, typer.Option(help="Stops per scene.")] = 8,
    trees: Annotated[int, typer.Option(help="Boosted trees.")] = 400,
    depth: Annotated[int, typer.Option(help="Depth of each tree.")] = 4,
    max_change: Annotated[float, typer.Option(help="The correction is clipped to 1 ± this.")] = 0.1,
    folds: Annotated[int, typer.Option(help="Cross-validation folds (whole scenes).")] = 5,
) -> None:
    """Train the fertilizing characterizer's radius correction on simulated strips; write ONNX.

    The shipped model: rowsight train radius --out src/rowsight/models/radius.onnx
    """
    from rowsight.cli.progress import progress_bar
    from rowsight.train.cropweed import parse_seeds
    from rowsight.train.radius import RadiusTraining, train_radius

    if not 0 <= max_change < 1:
        raise InputError("--max-change", "a value in [0, 1)", str(max_change))
    job = RadiusTraining(out, parse_seeds(seeds, "--seeds"), work, frames, trees, depth, max_change=max_change,
                         folds=folds)
    command = "rowsight " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with progress_bar("training") as progress:
        path = train_radius(job, command, lambda _what, i, n: progress(i, n))
    cv = json.loads(path.with_suffix(".json").read_text())["cross_validation"]
    typer.echo(f"wrote {path}: cross-validated e_R {cv['before']['e_R_pct']:.2f} -> {cv['after']['e_R_pct']:.2f} % "
               f"(worst scene {cv['before']['e_R_pct_worst_scene']:.2f} -> {cv['after']['e_R_pct_worst_scene']:.2f})")


def _width_range(text: str | None) -> tuple[int, int] | None:
    """``"320-480"`` → ``(320, 480)``; ``None`` stays ``None``."""
    if text is None:
        return None
    lo, sep, hi = text.partition("-")
    if not sep or not lo.strip().isdigit() or not hi.strip().isdigit():
        raise InputError("--input-widths", "two widths in px as MIN-MAX (e.g. 320-480)", repr(text))
    return int(lo), int(hi)


@train_app.command("corridor-seg")
def corridor_seg(
    out: Annotated[Path, typer.Option("--out", help="The .onnx corridor segmenter to write (a .json beside it).")],
    seeds: Annotated[str, typer.Option(help="Simulated corridor seeds to train on (keep apart from the report "
                                            "seeds 0-29 and the tuning seeds 100-119).")] = "200-259",
    val_seeds: Annotated[str | None, typer.Option(help="Seeds held out to measure pixel accuracy.")] = "260-263",
    epochs: Annotated[int, typer.Option(help="Passes over the frames (each a fresh augmentation).")] = 36,
    frames_per_seed: Annotated[int, typer.Option(help="Frames rendered per seed.")] = 8,
    cache: Annotated[Path, typer.Option(help="Folder of rendered frames reused between runs.")] = Path(
        "/tmp/rowsight_corridor_seg"),
    threads: Annotated[int, typer.Option(help="PyTorch CPU threads.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of initialisation, order and augmentation.")] = 0,
    width: Annotated[int, typer.Option(help="Channels of the network's first stage (wider: more accurate, slower: "
                                            "about width²).")] = 12,
    obstruction_frames: Annotated[bool, typer.Option(
        "--obstruction-frames", help="Also train on the leaf-obstruction frames of the same seeds (poses before "
                                     "obstacles, leaves over the lens): the obstruction detector's model.")] = False,
    obstacle_weight: Annotated[float, typer.Option(help="Loss weight of the obstacle class.")] = 1.0,
    obstacle_seeds: Annotated[str | None, typer.Option(help="More seeds, each with an obstacle, whose frames "
                                                            "before it are added (e.g. 300-379).")] = None,
    leaf_cache: Annotated[Path | None, typer.Option(help="The leaf trainer's frame cache to reuse for "
                                                          "--obstruction-frames.")] = None,
    input_widths: Annotated[str | None, typer.Option(help="Train at several scales: input widths MIN-MAX px "
                                                          "(e.g. 320-480); the model then runs at the middle "
                                                          "width.")] = None,
    hard_negatives: Annotated[Path | None, typer.Option(help="An obstruction network (.onnx) whose false "
                                                             "'blocked' calls on the training seeds' driven "
                                                             "paths are added as frames (hard negatives).")] = None,
    hard_negative_keep: Annotated[int, typer.Option(help="At most this many hard-negative frames per seed.")] = 8,
    hard_negative_seeds: Annotated[str | None, typer.Option(help="Corridor seeds to mine the hard negatives in "
                                                                 "(default: --seeds).")] = None,
) -> None:
    """Train the under-canopy segmenter (sky, soil, stalk, leaf, weed, obstacle) on simulated corridors; write ONNX.

    The shipped models: rowsight train corridor-seg --out src/rowsight/models/corridor_seg.onnx (the row
    detector's; about 10 min of training on one core after the frames are rendered), and rowsight train
    corridor-seg --out src/rowsight/models/obstruction_seg.onnx --seeds 200-299 --val-seeds 400-403
    --obstruction-frames --obstacle-weight 3 --obstacle-seeds 300-379 --epochs 30 --width 16 --input-widths 400-560
    (the obstruction detector's; about an hour on two cores).
    """
    from rowsight.train.corridor_seg import train_corridor_seg
    from rowsight.train.cropweed import parse_seeds

    train = parse_seeds(seeds, "--seeds")
    val = parse_seeds(val_seeds, "--val-seeds") if val_seeds else None
    result = train_corridor_seg(out, seeds=train, val_seeds=val, epochs=epochs, frames_per_seed=frames_per_seed,
                                cache=cache, threads=threads, seed=seed, width=width,
                                with_obstruction_frames=obstruction_frames,
                                obstacle_weight=obstacle_weight, leaf_cache=leaf_cache,
                                obstacle_seeds=parse_seeds(obstacle_seeds, "--obstacle-seeds") if obstacle_seeds
                                else (), input_widths=_width_range(input_widths),
                                hard_negatives=hard_negatives, hard_negative_keep=hard_negative_keep,
                                hard_negative_seeds=parse_seeds(hard_negative_seeds, "--hard-negative-seeds")
                                if hard_negative_seeds else None,
                                command="rowsight " + " ".join(shlex.quote(a) for a in sys.argv[1:]))
    typer.echo(f"wrote {out} ({result.get('parameters', 0)} parameters, {result.get('seconds', 0):.0f} s)")
