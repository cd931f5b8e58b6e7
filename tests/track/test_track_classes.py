"""Every tracker reports each plant's class (``Tracks.class_ids``): the class of its matched detection, and for a
box predicted without one (``det_index`` −1) the class of the plant's latest matched detection."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.tracks import Tracks
from rowsight.sim.replay import ReplayNoise
from rowsight.track.base import TRACKERS, create_tracker, load_builtin_trackers
from tests.track.fields import back_and_forth, detections, ground_truth, make_field

load_builtin_trackers()


def test_tracks_class_ids_default_to_zeros_and_are_checked() -> None:
    t = Tracks(np.array([3, 4]), np.zeros((2, 4)))
    assert t.class_ids.tolist() == [0, 0] and not t.class_ids.flags.writeable
    t = Tracks(np.array([3, 4]), np.zeros((2, 4)), class_ids=[1, 0])
    assert t[1].class_ids.tolist() == [0] and t[np.array([True, False])].class_ids.tolist() == [1]
    assert Tracks.empty().class_ids.shape == (0,)
    with pytest.raises(InputError, match=r"Tracks\.class_ids of length 2"):
        Tracks(np.array([3, 4]), np.zeros((2, 4)), class_ids=[1])


@pytest.mark.parametrize("name", TRACKERS.names())
def test_trackers_report_the_class_of_the_plant(name: str) -> None:
    gt = ground_truth(make_field(plants_per_lane=8, seed=5), back_and_forth(40, 30, 20.0))
    noise = ReplayNoise(jitter_px=1.0, size_jitter=0.02, drop_rate=0.15, fp_per_frame=0.0)  # misses: fill-ins
    dets = detections(gt, noise, seed=5)
    tracker = create_tracker(name)
    last_class: dict[int, int] = {}
    predicted = 0
    for f in sorted(dets):
        d = dets[f]
        d = d.__class__(d.xyxy, d.scores, d.data["gt_id"] % 2, d.masks, d.centroids, d.areas, d.data)  # weeds: odd ids
        t = tracker.update(d, t_s=f / 30.0)
        matched = t.det_index >= 0
        np.testing.assert_array_equal(t.class_ids[matched], d.class_ids[t.det_index[matched]])
        for pid, cls, di in zip(t.ids.tolist(), t.class_ids.tolist(), t.det_index.tolist(), strict=True):
            if di < 0:
                predicted += 1
                assert cls == last_class[pid], (name, f, pid)
            last_class[pid] = cls
    assert last_class and set(last_class.values()) == {0, 1}
    if name == "fieldmap":
        assert predicted > 0  # the field-map tracker fills missed plants in: their class came from the map
