"""The field-like noise models of rowsight.sim.replay: correlated jitter, burst misses, weeds, merges."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from rowsight.core.boxes import box_centers
from rowsight.io.mot import MotRecords
from rowsight.sim.replay import (
    NOISE_PRESETS,
    ORIGIN_MERGED,
    ORIGIN_PLANT,
    ORIGIN_RANDOM_FP,
    ORIGIN_WEED,
    ReplayNoise,
    noise_preset,
    replay_detections,
    weed_field,
)
from rowsight.sim.trajectories import gt_image_motion
from tests.sim.test_trajectories import SIZE, moving_field_gt

QUIET = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0)


def static_gt(frames: int = 400, per_frame: int = 12, seed: int = 42) -> MotRecords:
    """Fixed boxes well apart inside an 810 × 1080 image (no clipping, no close neighbours)."""
    xs, ys = np.meshgrid(np.linspace(150, 660, 3), np.linspace(150, 930, 4))
    c = np.column_stack([xs.ravel(), ys.ravel()])[:per_frame]
    wh = np.random.default_rng(seed).uniform(80, 100, (len(c), 2))
    frame = np.repeat(np.arange(1, frames + 1), len(c))
    ids = np.tile(np.arange(1, len(c) + 1), frames)
    boxes = np.tile(np.column_stack([c - wh / 2, c + wh / 2]), (frames, 1))
    return MotRecords(frame, ids, boxes, np.ones(len(frame)))


def seen_matrix(out: dict, n_ids: int) -> np.ndarray:
    """``(T, n_ids)`` bool: plant id ``k + 1`` detected (as itself) in frame ``t + 1``."""
    seen = np.zeros((len(out), n_ids), dtype=bool)
    for f, d in out.items():
        g = d.data["gt_id"][d.data["origin"] == ORIGIN_PLANT]
        seen[f - 1, g - 1] = True
    return seen


def run_lengths(flags: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a 1-D bool array."""
    padded = np.r_[False, flags, False].astype(int)
    d = np.diff(padded)
    return (np.flatnonzero(d == -1) - np.flatnonzero(d == 1)).tolist()


# ---- presets and scaling ------------------------------------------------------------------------


def test_white_preset_is_the_default_and_field_turns_every_model_on():
    assert NOISE_PRESETS["white"] == ReplayNoise()
    field = NOISE_PRESETS["field"]
    assert field.jitter_corr > 0 and field.burst_rate > 0 and field.shadow_rate > 0
    assert field.weeds_per_image > 0 and field.merge_rate > 0


@pytest.mark.parametrize("k", [1.0, 2.0, 4.0])
def test_white_scaling_is_the_old_benchmark_formula(k):
    assert noise_preset("white", k) == ReplayNoise(3.0 * k, 0.05 * k, min(0.05 * k, 0.9), 0.3 * k)


SCALED = {"jitter_px", "size_jitter", "drop_rate", "fp_per_frame", "frame_drop_rate", "burst_rate",
          "shadow_rate", "weeds_per_image", "merge_rate"}


@pytest.mark.parametrize("name", [f.name for f in fields(ReplayNoise)])
def test_field_scaling_multiplies_counts_not_shapes(name):
    base = replace_nonzero(NOISE_PRESETS["field"])
    two = base.scaled(2.0)
    expect = getattr(base, name) * 2 if name in SCALED else getattr(base, name)
    assert getattr(two, name) == pytest.approx(min(expect, 0.9 if name == "drop_rate" else expect))


def replace_nonzero(noise: ReplayNoise) -> ReplayNoise:
    return ReplayNoise(**{**noise.as_dict(), "frame_drop_rate": 0.01})


def test_scaling_caps_probabilities():
    big = NOISE_PRESETS["field"].scaled(200.0)
    assert big.drop_rate == 0.9 and big.burst_rate == 1.0 and big.merge_rate == 1.0 and big.shadow_rate == 1.0


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(KeyError, match="white, field"):
        noise_preset("lab")


@pytest.mark.parametrize(
    "field, value",
    [("jitter_corr", 1.0), ("jitter_corr", -0.1), ("burst_rate", 1.5), ("burst_len_frames", 0.5),
     ("shadow_len_frames", 0.0), ("shadow_drop_rate", 2.0), ("weeds_per_image", -1.0), ("weed_size", 0.0),
     ("weed_detect_rate", -0.1), ("merge_rate", 1.1), ("merge_len_frames", 0.9), ("merge_gap_px", -5.0)],
)
def test_invalid_field_noise(field, value):
    with pytest.raises(ValueError):
        ReplayNoise(**{field: value})


# ---- determinism --------------------------------------------------------------------------------


def test_field_replay_is_deterministic_per_seed_and_prefix_stable():
    gt = moving_field_gt()
    noise = NOISE_PRESETS["field"].scaled(2.0)
    a, b, c = (replay_detections(gt, noise, s) for s in (5, 5, 6))
    short = replay_detections(gt, noise, 5, num_frames=40)
    assert all(np.array_equal(a[f].xyxy, b[f].xyxy) and np.array_equal(a[f].scores, b[f].scores) for f in a)
    assert all(np.array_equal(short[f].xyxy, a[f].xyxy) for f in short)
    assert any(len(a[f]) != len(c[f]) or not np.allclose(a[f].xyxy, c[f].xyxy) for f in a)


def test_columns_are_consistent():
    out = replay_detections(moving_field_gt(spacing=200.0), NOISE_PRESETS["field"].scaled(4.0), 0)
    origin = np.concatenate([d.data["origin"] for d in out.values()])
    gt_id = np.concatenate([d.data["gt_id"] for d in out.values()])
    origin_id = np.concatenate([d.data["origin_id"] for d in out.values()])
    assert set(np.unique(origin)) == {ORIGIN_PLANT, ORIGIN_MERGED, ORIGIN_WEED, ORIGIN_RANDOM_FP}
    true = np.isin(origin, [ORIGIN_PLANT, ORIGIN_MERGED])
    assert np.all(gt_id[true] > 0) and np.all(gt_id[~true] == -1)
    assert np.array_equal(origin_id[origin == ORIGIN_PLANT], gt_id[origin == ORIGIN_PLANT])
    assert np.all(origin_id[origin == ORIGIN_WEED] >= 0) and np.all(origin_id[origin == ORIGIN_RANDOM_FP] == -1)


# ---- correlated jitter --------------------------------------------------------------------------


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_ar1_jitter_keeps_the_marginal_std_and_has_the_correlation(rho):
    gt = static_gt(1500)
    noise = ReplayNoise(jitter_px=4.0, size_jitter=0.06, drop_rate=0.0, fp_per_frame=0.0, jitter_corr=rho)
    out = replay_detections(gt, noise, 2)
    centre = np.stack([box_centers(out[f].xyxy) for f in sorted(out)])  # (T, 12, 2), ordered by id
    size = np.stack([out[f].xyxy[:, 2:] - out[f].xyxy[:, :2] for f in sorted(out)])
    truth = gt.select(gt.frame == 1).xyxy
    err = centre - box_centers(truth)
    rel = size / (truth[:, 2:] - truth[:, :2]) - 1.0
    assert err.std() == pytest.approx(4.0, rel=0.08) and rel.std() == pytest.approx(0.06, rel=0.08)
    lag1 = np.mean([np.corrcoef(err[:-1, i, a], err[1:, i, a])[0, 1] for i in range(12) for a in (0, 1)])
    assert lag1 == pytest.approx(rho, abs=0.04)


def test_ar1_correlation_decays_over_a_gap():
    gt = static_gt(3000, per_frame=1)
    gt = gt.select(gt.frame % 2 == 1)  # the plant is seen every other frame
    noise = ReplayNoise(jitter_px=4.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, jitter_corr=0.8)
    out = replay_detections(gt, noise, 4)
    err = np.array([box_centers(out[f].xyxy)[0, 0] for f in range(1, 3001, 2)])
    assert np.corrcoef(err[:-1], err[1:])[0, 1] == pytest.approx(0.64, abs=0.05)


# ---- burst misses -------------------------------------------------------------------------------


@pytest.mark.parametrize("rate, length", [(0.02, 2.0), (0.01, 6.0), (0.05, 4.0)])
def test_plant_bursts_have_the_mean_length_and_share(rate, length):
    gt = static_gt(2000)
    noise = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, burst_rate=rate,
                        burst_len_frames=length)
    missed = ~seen_matrix(replay_detections(gt, noise, 3), 12)
    share = rate / (rate + 1.0 / length)
    assert missed.mean() == pytest.approx(share, rel=0.12)
    runs = [r for i in range(12) for r in run_lengths(missed[:, i])]
    assert np.mean(runs) == pytest.approx(length, rel=0.12)


def test_plant_bursts_add_to_independent_drops():
    gt = static_gt(2000)
    noise = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.05, fp_per_frame=0.0, burst_rate=0.02,
                        burst_len_frames=3.0)
    missed = ~seen_matrix(replay_detections(gt, noise, 3), 12)
    bad = 0.02 / (0.02 + 1 / 3)
    assert missed.mean() == pytest.approx(bad + (1 - bad) * 0.05, rel=0.1)


def test_shadow_bursts_drop_whole_frames_in_runs():
    gt = static_gt(6000, per_frame=3)
    noise = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, shadow_rate=0.05,
                        shadow_len_frames=3.0, shadow_drop_rate=1.0)
    seen = seen_matrix(replay_detections(gt, noise, 9), 3)
    dark = ~seen.any(axis=1)
    assert np.array_equal(seen.all(axis=1), ~dark)  # a frame is all seen or all missed
    assert dark.mean() == pytest.approx(0.05 / (0.05 + 1 / 3), rel=0.15)
    assert np.mean(run_lengths(dark)) == pytest.approx(3.0, rel=0.15)


def test_shadow_drop_rate_is_the_share_missed_in_a_shadow():
    gt = static_gt(6000, per_frame=3)
    noise = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, shadow_rate=0.05,
                        shadow_len_frames=4.0, shadow_drop_rate=0.5)
    seen = seen_matrix(replay_detections(gt, noise, 9), 3)
    expected = 0.5 * 0.05 / (0.05 + 1 / 4)
    assert 1 - seen.mean() == pytest.approx(expected, rel=0.15)


# ---- persistent false positives fixed in the field ----------------------------------------------

WEEDS = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, weeds_per_image=2.0,
                    weed_detect_rate=1.0)


def weed_detections(out: dict) -> dict[int, dict[int, np.ndarray]]:
    """``{weed index: {frame: box}}``."""
    found: dict[int, dict[int, np.ndarray]] = {}
    for f, d in out.items():
        sel = d.data["origin"] == ORIGIN_WEED
        for k, b in zip(d.data["origin_id"][sel], d.xyxy[sel], strict=True):
            found.setdefault(int(k), {})[f] = b
    return found


def test_weeds_move_with_the_field():
    gt = moving_field_gt()
    out = replay_detections(gt, WEEDS, 0)
    offset = gt_image_motion(gt, SIZE).offset_px
    found = weed_detections(out)
    assert len(found) >= 3
    for frames in found.values():
        whole = {f: b for f, b in frames.items() if b[0] > 0 and b[1] > 0 and b[2] < 810 and b[3] < 1080}
        if len(whole) < 2:
            continue
        field_xy = np.array([box_centers(b[None])[0] - offset[f - 1] for f, b in whole.items()])
        assert np.ptp(field_xy, axis=0).max() < 1e-6  # the same field position in every frame
        assert len(frames) >= 5  # seen over many frames: it persists


def test_weeds_never_overlap_plants_and_lie_on_the_swept_ground():
    gt = moving_field_gt()
    wf = weed_field(gt, WEEDS.scaled(1.0), 3, SIZE)
    assert len(wf.xy_px) > 0
    for f in range(1, gt.max_frame() + 1):
        plants = gt.xyxy[gt.frame == f]
        w = wf.boxes_at(f)
        overlap = ((plants[:, None, 0] < w[None, :, 2]) & (plants[:, None, 2] > w[None, :, 0])
                   & (plants[:, None, 1] < w[None, :, 3]) & (plants[:, None, 3] > w[None, :, 1]))
        assert not overlap.any()
    out = replay_detections(gt, WEEDS, 3)
    assert set(weed_detections(out)) == set(range(len(wf.xy_px)))  # every weed is seen at some point


def test_weed_count_and_detection_rate():
    gt = moving_field_gt()
    noise = ReplayNoise(jitter_px=2.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0, weeds_per_image=4.0,
                        weed_detect_rate=0.6)
    off = gt_image_motion(gt, SIZE).offset_px
    ratio = np.prod(np.array(SIZE) + np.ptp(off, axis=0)) / np.prod(SIZE)
    counts, seen, visible = [], 0, 0
    for seed in range(20):
        wf = weed_field(gt, noise, seed, SIZE)
        counts.append(len(wf.xy_px))
        out = replay_detections(gt, noise, seed)
        seen += sum(int((d.data["origin"] == ORIGIN_WEED).sum()) for d in out.values())
        for f in out:
            b = wf.boxes_at(f)
            visible += int(np.sum((b[:, 2] > 0) & (b[:, 0] < 810) & (b[:, 3] > 0) & (b[:, 1] < 1080)))
    # weeds that would overlap a plant are redrawn, so the count is the Poisson mean (few are given up)
    assert np.mean(counts) == pytest.approx(4.0 * ratio, rel=0.2)
    assert seen / visible == pytest.approx(0.6, abs=0.03)


def test_no_weeds_without_ground_truth():
    wf = weed_field(MotRecords.empty(), WEEDS, 0, SIZE, num_frames=5)
    assert wf.xy_px.shape == (0, 2)
    assert all(len(d) == 0 for d in replay_detections(MotRecords.empty(), WEEDS, 0, num_frames=5).values())


# ---- merged neighbours --------------------------------------------------------------------------


def pair_gt(frames: int = 600, gap: float = 20.0) -> MotRecords:
    """Plants 1 and 2 *gap* px apart side by side (2 is larger), plant 3 far from both."""
    b = np.array([[100.0, 100, 200, 200], [200 + gap, 90, 330 + gap, 210], [500, 700, 600, 800]])
    return MotRecords(np.repeat(np.arange(1, frames + 1), 3), np.tile([1, 2, 3], frames), np.tile(b, (frames, 1)),
                      np.ones(3 * frames))


def test_merged_neighbours_become_one_union_box():
    gt = pair_gt(50)
    noise = ReplayNoise(**{**QUIET.as_dict(), "merge_rate": 1.0, "merge_len_frames": 1e6, "merge_gap_px": 30.0})
    for d in replay_detections(gt, noise, 0).values():
        assert len(d) == 2
        m = d.data["origin"] == ORIGIN_MERGED
        assert d.xyxy[m].tolist() == [[100.0, 90.0, 350.0, 210.0]]
        assert d.data["gt_id"][m].tolist() == [2] and d.data["origin_id"][m].tolist() == [1]
        assert d.data["gt_id"][~m].tolist() == [3]


@pytest.mark.parametrize("gap, threshold, merges", [(20.0, 30.0, True), (40.0, 30.0, False), (0.0, 0.0, False)])
def test_only_pairs_closer_than_the_gap_merge(gap, threshold, merges):
    noise = ReplayNoise(**{**QUIET.as_dict(), "merge_rate": 1.0, "merge_len_frames": 1e6, "merge_gap_px": threshold})
    out = replay_detections(pair_gt(20, gap), noise, 0)
    n_merged = sum(int((d.data["origin"] == ORIGIN_MERGED).sum()) for d in out.values())
    assert (n_merged == 20) if merges else (n_merged == 0)


def test_merges_persist_for_the_mean_length():
    noise = ReplayNoise(**{**QUIET.as_dict(), "merge_rate": 0.05, "merge_len_frames": 5.0, "merge_gap_px": 30.0})
    out = replay_detections(pair_gt(4000), noise, 1)
    merged = np.array([bool((out[f].data["origin"] == ORIGIN_MERGED).any()) for f in sorted(out)])
    runs = run_lengths(merged)
    assert np.mean(runs) == pytest.approx(5.0, rel=0.12)
    assert merged.mean() == pytest.approx(0.05 / (0.05 + 1 / 5), rel=0.2)


def test_a_merged_box_is_missed_only_when_both_plants_are():
    noise = ReplayNoise(**{**QUIET.as_dict(), "drop_rate": 0.5, "merge_rate": 1.0, "merge_len_frames": 1e6,
                           "merge_gap_px": 30.0})
    out = replay_detections(pair_gt(2000), noise, 2)
    kept = np.mean([bool((d.data["origin"] == ORIGIN_MERGED).any()) for d in out.values()])
    assert kept == pytest.approx(0.75, abs=0.03)
