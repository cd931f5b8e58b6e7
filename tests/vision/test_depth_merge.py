"""Depth-and-shape merging: a grass tuft's blades join, neighbouring rosettes and crops stay apart."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.depth_merge import DepthMergeConfig, merge_by_depth_and_shape, relabel

GSD = 0.001  # 1 mm per pixel
H, W = 200, 300


def blank(noise_m: float = 0.001, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((H, W), np.int32), np.random.default_rng(seed).normal(0.0, noise_m, (H, W))


def tuft(lab: np.ndarray, hgt: np.ndarray, base: tuple[int, int], angles: list[float], first: int,
         stems: bool = True, start_px: int = 10) -> None:
    """Blades radiating from *base*: coloured from *start_px* out, raised from the base (the stem colour misses)."""
    b = np.array(base, float)
    for k, deg in enumerate(angles):
        d = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])
        p0, p1 = (b + start_px * d).astype(int), (b + 60 * d).astype(int)
        cv2.line(lab, tuple(p0), tuple(p1), first + k, 3)
        m = np.zeros((H, W), np.uint8)
        cv2.line(m, tuple(b.astype(int)) if stems else tuple(p0), tuple(p1), 1, 3)
        hgt[m > 0] = 0.02


def rosette(lab: np.ndarray, hgt: np.ndarray, centre: tuple[int, int], r: int, label: int, h: float = 0.03) -> None:
    cv2.circle(lab, centre, r, label, -1)
    m = np.zeros((H, W), np.uint8)
    cv2.circle(m, centre, r, 1, -1)
    hgt[m > 0] = h


@pytest.mark.parametrize("angles", [[-60, -90, -120], [-30, -80, -150, -100], [0, 180]])
def test_the_blades_of_a_tuft_are_joined_through_their_raised_stems(angles: list[float]) -> None:
    lab, hgt = blank()
    tuft(lab, hgt, (150, 150), angles, 1)
    r = merge_by_depth_and_shape(lab, hgt, GSD)
    assert r.n_plants == 1 and r.depth_ok and r.reason == ""
    assert "depth" in r.link_kind.tolist()
    assert r.noise_m == pytest.approx(0.001, rel=0.2)


def test_without_depth_the_blades_pointing_to_one_base_are_joined_by_shape() -> None:
    lab, _ = blank()
    tuft(lab, np.zeros((H, W)), (150, 150), [-50, -90, -130], 1)
    r = merge_by_depth_and_shape(lab, None, GSD)
    assert r.n_plants == 1 and set(r.link_kind.tolist()) == {"shape"} and not r.depth_ok


@pytest.mark.parametrize("gap_px", [2, 5, 12])
def test_two_neighbouring_rosettes_touching_only_through_soil_stay_apart(gap_px: int) -> None:
    lab, hgt = blank()
    rosette(lab, hgt, (80, 100), 25, 1)
    rosette(lab, hgt, (80 + 50 + gap_px, 100), 25, 2)
    r = merge_by_depth_and_shape(lab, hgt, GSD)
    assert r.groups.tolist() == [0, 1] and len(r.links) == 0


def test_a_crop_is_never_merged_with_a_weed_even_through_raised_leaves() -> None:
    lab, hgt = blank()
    rosette(lab, hgt, (100, 100), 30, 1)  # the crop
    tuft(lab, hgt, (150, 100), [-20, 20], 2, start_px=12)  # a weed whose stems touch the crop's raised leaves
    hgt[95:105, 125:150] = 0.02  # a raised bridge from the crop to the weed's base
    r = merge_by_depth_and_shape(lab, hgt, GSD, protected=[True, False, False])
    assert r.groups[0] not in r.groups[1:].tolist()
    assert r.groups[1] == r.groups[2]  # the weed's two blades are still one plant
    assert not (r.links == 0).any()


def test_a_badly_fitted_soil_switches_depth_links_off_and_says_why() -> None:
    lab, hgt = blank()
    rosette(lab, hgt, (80, 100), 25, 1)
    rosette(lab, hgt, (135, 100), 25, 2)
    hgt += 0.05  # the soil model is 5 cm off: everything looks raised
    r = merge_by_depth_and_shape(lab, hgt, GSD, config=DepthMergeConfig(noise_m=0.001))
    assert not r.depth_ok and "soil model" in r.reason and r.groups.tolist() == [0, 1]


def test_relabel_maps_parts_to_plants() -> None:
    lab = np.array([[0, 1, 2], [3, 0, 2]])
    np.testing.assert_array_equal(relabel(lab, np.array([0, 1, 0])), [[0, 1, 2], [1, 0, 2]])


@pytest.mark.parametrize(("labels", "height", "gsd", "protected"), [
    (np.zeros((5, 5), np.float32), None, GSD, None),
    (np.array([[0, 2]]), None, GSD, None),  # label 1 missing
    (np.array([[0, 1]]), np.zeros((2, 2)), GSD, None),
    (np.array([[0, 1]]), None, 0.0, None),
    (np.array([[1, 2]]), None, GSD, [True]),
])
def test_bad_input_is_one_line(labels: np.ndarray, height: np.ndarray | None, gsd: float, protected: list | None
                               ) -> None:
    with pytest.raises(InputError) as exc:
        merge_by_depth_and_shape(labels, height, gsd, protected)
    assert "\n" not in str(exc.value)
