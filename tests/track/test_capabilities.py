"""Every registered tracker does what its declared capabilities say (trackers added later are covered too)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import ConfigError
from rowsight.track.base import (
    TRACKERS,
    ResumableTracker,
    check_tracker,
    create_tracker,
    load_builtin_trackers,
    tracker_capabilities,
)
from tests.conftest import make_detections

load_builtin_trackers()
NAMES = TRACKERS.names()
CAMERA = Camera.nadir(height_m=1.5, width_px=810, height_px=1080, fx_px=1280.0)


def _frames(n: int = 30) -> list:
    # two plants moving down the image, as under a robot driving forward
    return [make_detections([(300.0, 150.0 + 12.0 * i), (520.0, 200.0 + 12.0 * i)], size=100.0) for i in range(n)]


@pytest.mark.parametrize("name", NAMES)
def test_resumable_is_declared_exactly_when_implemented(name):
    caps = tracker_capabilities(name)
    assert isinstance(create_tracker(name, camera=CAMERA), ResumableTracker) == caps.resumable


@pytest.mark.parametrize("name", NAMES)
def test_a_tracker_that_does_not_need_images_runs_without_them(name):
    if tracker_capabilities(name).needs_images:
        pytest.skip("needs images")
    trk = create_tracker(name, camera=CAMERA)
    for i, d in enumerate(_frames(10)):
        trk.update(d, t_s=i / 30.0)


@pytest.mark.parametrize("name", NAMES)
def test_field_pose_trackers_report_field_positions(name):
    caps = tracker_capabilities(name)
    trk = create_tracker(name, camera=CAMERA)
    out = [trk.update(d, t_s=i / 30.0) for i, d in enumerate(_frames())]
    if caps.field_pose:
        assert len(out[-1]) and np.isfinite(out[-1].xy_field_m).all()
        assert np.isfinite(trk.last_pose.T_field_robot.x_m)  # type: ignore[attr-defined]
    else:
        with pytest.raises(ConfigError, match="field pose"):
            check_tracker(name, images=True, purpose="spray", field_pose=True)


@pytest.mark.parametrize("name", [n for n in NAMES if tracker_capabilities(n).resumable])
def test_a_resumed_tracker_continues_as_the_uninterrupted_one(name):
    frames = _frames(40)
    whole = create_tracker(name, camera=CAMERA)
    ref = [whole.update(d, t_s=i / 30.0) for i, d in enumerate(frames)]
    first = create_tracker(name, camera=CAMERA)
    for i, d in enumerate(frames[:20]):
        first.update(d, t_s=i / 30.0)
    assert isinstance(first, ResumableTracker)
    state = json.loads(json.dumps(first.state_dict()))  # what the ledger stores
    second = create_tracker(name, camera=CAMERA)
    assert isinstance(second, ResumableTracker)
    second.load_state_dict(state, resume_sigma_m=None)
    second.prime(None, frames[19])
    for i, d in enumerate(frames[20:], start=20):
        got = second.update(d, t_s=i / 30.0)
        assert np.array_equal(got.ids, ref[i].ids)
        assert np.allclose(got.xy_field_m, ref[i].xy_field_m, equal_nan=True)


def test_check_tracker_names_the_trackers_that_would_do():
    with pytest.raises(ConfigError, match="use fieldmap"):
        check_tracker("sort", images=False, purpose="spray", field_pose=True, resumable=True)
    assert check_tracker("fieldmap", images=False, purpose="spray", field_pose=True, resumable=True).resumable
