"""Border flags and the trim of thin appendages that join a whole plant to one the border cuts."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rowsight.detect.characterize_border import touches_border_full, trim_border_appendages


def make_labels(h: int = 60, w: int = 80) -> np.ndarray:
    return np.zeros((h, w), np.uint16)


def disc(lab: np.ndarray, cx: int, cy: int, r: int, value: int) -> None:
    cv2.circle(lab, (cx, cy), r, int(value), -1)


def full_mask(lab: np.ndarray, scale: int = 2) -> np.ndarray:
    h, w = lab.shape
    return cv2.resize((lab > 0).astype(np.uint8), (w * scale, h * scale), interpolation=cv2.INTER_NEAREST) > 0


def test_a_whole_plant_joined_to_a_sliver_on_the_edge_loses_the_sliver_and_is_whole():
    lab = make_labels()
    disc(lab, 40, 30, 14, 1)            # the whole plant, 16 px from the top edge
    lab[0:3, 30:52] = 1                 # a cut neighbour's leaf tip along the edge, 3 px thick
    lab[3:17, 40:42] = 1                # the thin bridge where it touches the plant
    disc(lab, 70, 50, 6, 2)             # another plant, untouched
    before = lab.copy()
    mask = full_mask(lab)
    border = touches_border_full(lab, mask, 2, 1)
    assert border.tolist() == [True, False]
    out, flags = trim_border_appendages(lab, 2, border, mask, 1, open_px=3)
    np.testing.assert_array_equal(lab, before)  # the input is not modified
    assert flags.tolist() == [False, False]
    assert not (out[0:3] == 1).any() and (out == 1).sum() > 0.9 * np.pi * 14 ** 2
    np.testing.assert_array_equal(out == 2, before == 2)
    assert not touches_border_full(out, mask, 2, 1)[0]


def test_a_plant_the_border_really_cuts_stays_cut():
    lab = make_labels()
    disc(lab, 40, 5, 14, 1)             # its body runs off the top edge
    mask = full_mask(lab)
    border = touches_border_full(lab, mask, 1, 1)
    out, flags = trim_border_appendages(lab, 1, border, mask, 1, open_px=3)
    assert flags.tolist() == [True]
    np.testing.assert_array_equal(out, lab)


def test_own_leaf_tips_away_from_the_border_are_kept():
    lab = make_labels()
    disc(lab, 40, 35, 12, 1)
    lab[20:23, 40:42] = 1               # a thin leaf tip pointing up, short of the border
    lab[35:37, 52:60] = 1               # another pointing right
    lab[0:3, 30:52] = 1
    lab[3:23, 36:38] = 1                # the bridge to the sliver on the edge
    mask = full_mask(lab)
    out, flags = trim_border_appendages(lab, 1, touches_border_full(lab, mask, 1, 1), mask, 1, open_px=3)
    assert flags.tolist() == [False]
    assert (out[35:37, 52:60] == 1).all()  # the tip that does not reach the edge stays


@pytest.mark.parametrize("open_px", [0, -1])
def test_no_opening_no_trim(open_px):
    lab = make_labels()
    disc(lab, 40, 30, 14, 1)
    lab[0:3, 30:52] = 1
    lab[3:17, 40:42] = 1
    mask = full_mask(lab)
    border = touches_border_full(lab, mask, 1, 1)
    out, flags = trim_border_appendages(lab, 1, border, mask, 1, open_px=open_px)
    assert out is lab and flags is border


def test_an_appendage_beyond_its_share_is_left():
    lab = make_labels()
    disc(lab, 40, 40, 8, 1)             # a small plant
    lab[0:4, 0:80] = 1                  # a long sliver along the whole edge: more than a quarter of it
    lab[4:33, 40:42] = 1
    mask = full_mask(lab)
    out, flags = trim_border_appendages(lab, 1, touches_border_full(lab, mask, 1, 1), mask, 1, open_px=3)
    assert flags.tolist() == [True]
    np.testing.assert_array_equal(out, lab)
