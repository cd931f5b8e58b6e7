"""The simulate application: render a top-down field sequence with ground truth to disk."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from rowsight.apps.common import Progress, no_progress
from rowsight.apps.settings import component_config
from rowsight.core.errors import InputError
from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown import describe_look, random_look, write_sequence

if TYPE_CHECKING:
    from rowsight.sim.strips import StripsSceneConfig
    from rowsight.sim.weeding import WeedingSceneConfig


def simulate_topdown_sequence(
    out: str | Path,
    scenario: str = "straight",
    seed: int = 0,
    frames: int | None = None,
    crop: str | None = None,
    config_path: str | Path | None = None,
    progress: Progress = no_progress,
    look_seed: int | None = None,
    min_visibility: float = 0.0,
) -> str:
    """Simulate and write a sequence folder; returns a one-line summary.

    Args:
        out: Sequence folder (MOTChallenge layout plus poses, odometry, plants, calibration).
        scenario: Motion scenario name.
        seed: Random seed (same seed, same sequence).
        frames: Frame count (``None``: the scenario's natural length).
        crop: A crop species (``lettuce``, ``cabbage``, ``oakleaf``, ``endive``, ``spinach``); overrides
            the config file and the random look.
        config_path: YAML with ``TopDownSimConfig`` keys (or a full rowsight config).
        progress: Called with ``(frames written, total)``.
        look_seed: Draw the whole field look (crop, camera, rows, soil, weeds, light) from this seed with
            :func:`rowsight.sim.topdown.random_look`, on top of the config file; ``None`` keeps the
            config's look.
        min_visibility: ``gt.txt`` leaves out crops less visible than this fraction (0.3: the
            MOTChallenge convention; 0 keeps every crop in view).

    Raises:
        InputError: A negative look seed or a visibility outside ``[0, 1]``.
    """
    cfg = component_config("simulator", "topdown", config_path)
    extra: dict[str, object] = {}
    if look_seed is not None:
        if look_seed < 0:
            raise InputError("--look-seed", "a non-negative integer", repr(look_seed))
        cfg = random_look(look_seed, cfg)
        extra["look_seed"] = int(look_seed)
    if crop is not None:
        cfg = dataclasses.replace(cfg, crop=crop)
    if not 0.0 <= min_visibility <= 1.0:
        raise InputError("--min-visibility", "a visible fraction in [0, 1]", repr(min_visibility))
    sim = SIMULATORS.build("topdown", cfg)
    run = sim.run(scenario, seed=seed, frames=frames)
    total = len(run)
    folder = write_sequence(
        run, out, progress=lambda done: progress(done, total), min_visibility=min_visibility, extra_meta=extra
    )
    crops = int((run.plants.class_ids == 0).sum())
    look = f"; look {look_seed}: {describe_look(cfg)}" if look_seed is not None else ""
    return f"{total} frames of '{scenario}' (seed {seed}, {crops} crop plants{look}) → {folder}"


def simulate_weeding_scene(
    out: str | Path,
    seed: int = 0,
    config_path: str | Path | None = None,
    config: WeedingSceneConfig | None = None,
) -> str:
    """Simulate and write a weeding scene folder (paper 002's gantry); returns a one-line summary.

    Args:
        out: Scene folder (``scene.json``, ``top/``, ``gt/``, ``world.npz``; see
            :mod:`rowsight.io.weeding_scene`).
        seed: Random seed (same seed, byte-identical files).
        config_path: YAML file with ``WeedingSceneConfig`` keys.
        config: A ``WeedingSceneConfig`` (instead of *config_path*).

    Raises:
        InputError: A negative seed.
        ConfigError: A bad config file (unknown key, value out of range), naming the file and key.
    """
    from rowsight.sim.weeding import FRAGMENTING_KINDS, WeedingSceneConfig, simulate_weeding

    if seed < 0:
        raise InputError("--seed", "a non-negative integer", repr(seed))
    cfg = config if config is not None else WeedingSceneConfig.from_file(config_path)
    scene = simulate_weeding(seed, cfg, out=out)
    gt = scene.ground_truth or ()
    sx, sy = scene.patch_m
    inside = [p for p in gt if 0.0 <= p.stem_xy_m[0] <= sx and 0.0 <= p.stem_xy_m[1] <= sy]
    crops = sum(p.is_crop for p in inside)
    weeds = [p for p in inside if not p.is_crop]
    fragmenting = sum(p.kind in FRAGMENTING_KINDS and p.fragments >= 2 for p in weeds)
    lux = f"{scene.illuminance_lux:,.0f} lx" if scene.illuminance_lux is not None else "unknown light"
    return (f"weeding scene seed {seed}: {crops} crops and {len(weeds)} weeds in the workspace "
            f"({fragmenting} fragmenting weeds), {len(gt) - len(inside)} plants around it, {lux} → {scene.path}")


def simulate_strips_scene(
    out: str | Path,
    seed: int = 0,
    frames: int | None = None,
    depth: bool = True,
    config_path: str | Path | None = None,
    config: StripsSceneConfig | None = None,
    progress: Progress = no_progress,
) -> str:
    """Simulate and write a strip-cropping scene folder (paper 001's tilted camera); returns a one-line summary.

    Args:
        out: Scene folder (see :mod:`rowsight.io.strips_scene`).
        seed: Random seed (same seed and arguments, byte-identical files).
        frames: Stops to render (default: the config's, 12).
        depth: Write depth images (``False``: ``--no-depth``).
        config_path: YAML file with ``StripsSceneConfig`` keys.
        config: A ``StripsSceneConfig`` (instead of *config_path*).
        progress: Called with ``(frames written, total)``.

    Raises:
        InputError: A negative seed or a frame count outside 1..500.
        ConfigError: A bad config file (unknown key, value out of range), naming the file and key.
    """
    from rowsight.sim.strips import StripsSceneConfig, simulate_strips

    if seed < 0:
        raise InputError("--seed", "a non-negative integer", repr(seed))
    if frames is not None and not 1 <= frames <= 500:
        raise InputError("--frames", "a frame count in 1..500", repr(frames))
    cfg = config if config is not None else StripsSceneConfig.from_file(config_path)
    scene = simulate_strips(seed, cfg, out=out, frames=frames, depth=depth, progress=progress)
    gt = scene.gt_plants
    small = sum(p.plant_class.startswith("small_") for p in gt)
    red = sum(p.species == "red_cabbage" for p in gt)
    needy = sum(p.needs_fertilizer for p in gt)
    strips = len(scene.meta.get("strips") or ())
    lux = f"{scene.illuminance_lux:,.0f} lx" if scene.illuminance_lux is not None else "unknown light"
    return (f"strips scene seed {seed}: {len(scene.frames)} frames, {strips} strips, {len(gt)} cabbages "
            f"({red} red, {small} small, {needy} needing fertilizer), {lux} → {scene.path}")
