"""``rowsight train``: train the models rowsight ships (PyTorch: the ``train`` extra)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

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
) -> None:
    """Train the plant detector on the simulator (and CWFID / Skopje when given); write an ONNX model."""
    from rowsight.cli.progress import progress_bar
    from rowsight.train.command import DetectorTraining, train_detector, training_config

    cfg = training_config(iterations, batch, crop_px, seed, threads, width, input_px)
    job = DetectorTraining(out, sim_images, sim_seed, cwfid, skopje, folds,
                           None if hold_out_fold < 0 else hold_out_fold, input_px, cfg)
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
