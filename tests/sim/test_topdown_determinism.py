"""Same seed → the same bytes; different seed → a different field and noise; any rendering order."""

from __future__ import annotations

import hashlib

import numpy as np

from tests.sim.conftest import small_sim


def _digest(images: list[np.ndarray]) -> str:
    h = hashlib.sha256()
    for im in images:
        h.update(im.tobytes())
    return h.hexdigest()


def test_same_seed_gives_byte_identical_images_and_truth() -> None:
    a = small_sim().run("stop-and-go", seed=7, frames=20)
    b = small_sim().run("stop-and-go", seed=7, frames=20)
    assert _digest([a.render(i) for i in range(0, 20, 3)]) == _digest([b.render(i) for i in range(0, 20, 3)])
    np.testing.assert_array_equal(a.plants.x_field_m, b.plants.x_field_m)
    np.testing.assert_array_equal(a.trajectory.x_m, b.trajectory.x_m)
    np.testing.assert_array_equal(a.odometry.x_m, b.odometry.x_m)
    ta, tb = a.truth(10), b.truth(10)
    np.testing.assert_array_equal(ta.ids, tb.ids)
    np.testing.assert_array_equal(ta.xyxy, tb.xyxy)


def test_different_seeds_differ_in_field_and_images() -> None:
    a = small_sim().run("straight", seed=1, frames=10)
    b = small_sim().run("straight", seed=2, frames=10)
    assert _digest([a.render(0)]) != _digest([b.render(0)])
    assert len(a.plants) != len(b.plants) or not np.allclose(a.plants.x_field_m, b.plants.x_field_m)


def test_rendering_order_does_not_change_the_bytes() -> None:
    run = small_sim().run("back-and-forth", seed=3, frames=40)
    late_first = [run.render(i) for i in (39, 20, 0)]
    run2 = small_sim().run("back-and-forth", seed=3, frames=40)
    in_order = [run2.render(i) for i in range(40)]
    for img, i in zip(late_first, (39, 20, 0), strict=True):
        np.testing.assert_array_equal(img, in_order[i])


def test_tiles_meet_without_seams() -> None:
    """A mosaic region is the same whichever tile size assembled it."""
    from rowsight.sim.topdown.mosaic import FieldMosaic

    run = small_sim().run("straight", seed=4, frames=10)
    args = (run.plants, run.soil, run.mosaic.m_per_px)
    r0, c0 = -60, -40
    a = FieldMosaic(*args, tile_px=64).region(r0, c0, r0 + 150, c0 + 300)
    b = FieldMosaic(*args, tile_px=256).region(r0, c0, r0 + 150, c0 + 300)
    np.testing.assert_array_equal(a, b)


def test_frames_carry_index_time_and_odometry(straight_run) -> None:
    item = straight_run[5]
    f = item.frame
    assert f.index == 5 and f.image.shape == (270, 202, 3) and f.image.dtype == np.uint8
    assert f.t_s == item.truth.t_s == 5 / 30.0
    assert f.odometry is not None and f.odometry.speed_mps > 0.3
    assert len(list(straight_run.frames())) == len(straight_run) == 60
