"""The field-map tracker's steps: motion from an unknown start, the local search, ids that are final,
visible-part reporting and its configuration."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.config import from_mapping
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.transforms import Pose2D
from rowsight.sim.replay import ReplayNoise
from rowsight.track.fieldmap import (
    AssociationConfig,
    FieldMapTracker,
    FieldMapTrackerConfig,
    LifecycleConfig,
    MotionConfig,
    ReportConfig,
)
from rowsight.track.fieldmap.motion import MotionModel
from rowsight.track.fieldmap.relocalize import register_local
from tests.conftest import make_detections
from tests.track.fields import IMAGE_SIZE, back_and_forth, detections, forward, ground_truth, id_map, make_field


def duplicates(ids: dict[int, list[int]]) -> int:
    return sum(len(v) - 1 for v in ids.values())


# ---------------------------------------------------------------------------------------- motion
def test_motion_model_learns_an_unknown_speed_in_a_few_frames():
    mm = MotionModel(MotionConfig())
    assert not mm.known and mm.sigma_v_mps == pytest.approx(3.0)
    for _ in range(5):
        mm.update(Pose2D(0.05, 0.0, 0.0), 1 / 30, 0.005)  # 1.5 m/s, far from the standing start
    assert mm.known
    assert mm.velocity.x_m == pytest.approx(1.5, rel=0.05)


def test_motion_model_uncertainty_grows_without_measurements_up_to_the_speed_limit():
    mm = MotionModel(MotionConfig(max_speed_mps=2.0))
    mm.update(Pose2D(0.01, 0.0, 0.0), 1 / 30, 0.005)
    before = mm.sigma_v_mps
    for _ in range(1000):
        mm.grow(1 / 30)
    assert before < mm.sigma_v_mps <= 2.0


# ---------------------------------------------------------------------------------------- local search
def _rows(n: int = 20, spacing: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(0)
    xs = np.arange(n) * spacing + rng.normal(0, 0.02, n)
    return np.column_stack([np.concatenate([xs, xs + 0.1]), np.repeat([-0.15, 0.15], n)])


@pytest.mark.parametrize("shift_m", [0.0, 0.04, 0.09, -0.07])
def test_local_search_finds_the_motion_within_the_prior(shift_m):
    plants = _rows()
    truth = Pose2D(2.0 + shift_m, 0.0, 0.0)
    view = plants[np.abs(plants[:, 0] - truth.x_m) < 0.5]
    res = register_local(truth.inverse().apply(view), plants, Pose2D(2.0, 0.0, 0.0), sigma_m=0.1,
                         search_radius_m=0.12)
    assert res.ok, res
    assert res.T_field_robot.x_m == pytest.approx(truth.x_m, abs=0.003)


def test_local_search_prefers_the_prediction_between_aliases_and_refuses_a_lattice_without_one():
    xs = np.arange(0, 6.0, 0.3)
    lattice = np.column_stack([np.concatenate([xs, xs]), np.repeat([-0.15, 0.15], len(xs))])
    view = lattice[np.abs(lattice[:, 0] - 3.0) < 0.5]
    det = Pose2D(3.0, 0.0, 0.0).inverse().apply(view)
    # a tight prior picks the nearer of two equally good alignments one spacing apart …
    near = register_local(det, lattice, Pose2D(3.02, 0.0, 0.0), sigma_m=0.05, search_radius_m=0.4)
    assert near.ok and near.T_field_robot.x_m == pytest.approx(3.0, abs=0.003)
    # … a vague one between them cannot tell, and says so
    vague = register_local(det, lattice, Pose2D(3.15, 0.0, 0.0), sigma_m=5.0, search_radius_m=0.4)
    assert not vague.ok and vague.reason == "ambiguous"


def test_local_search_reports_weak_support():
    plants = _rows()
    det = np.array([[10.0, 10.0], [11.0, 11.0], [12.0, 12.0]])  # nowhere near the map
    res = register_local(det, plants, Pose2D(2.0, 0.0, 0.0), sigma_m=0.1, search_radius_m=0.2)
    assert not res.ok and res.reason in ("weak", "no map nearby")


# ---------------------------------------------------------------------------------------- ids
@pytest.mark.parametrize("speed_px", [20.0, 45.0, 70.0])
def test_one_id_per_plant_from_a_standing_start_at_any_speed(speed_px):
    # the first frames give no velocity: the tracker must find the motion, not assume it stands still
    field = make_field(seed=11)
    ids = id_map(FieldMapTracker(), detections(ground_truth(field, forward(60, speed_px))))
    assert ids and duplicates(ids) == 0, {k: v for k, v in ids.items() if len(v) > 1}


@pytest.mark.parametrize("seed", [0, 1])
def test_one_id_per_plant_through_a_reversal_at_twice_the_speed(seed):
    field = make_field(seed=seed)
    dets = detections(ground_truth(field, back_and_forth(55, 50, 44.0)), ReplayNoise(3.0, 0.05, 0.05, 0.3), seed)
    assert duplicates(id_map(FieldMapTracker(), dets)) == 0


def test_a_merged_view_of_two_plants_never_gets_an_id():
    # two plants side by side; for three frames the detector sees one box around both
    cam = Camera.nadir(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    tr = FieldMapTracker(camera=cam)
    a, b = np.array([300.0, 500.0]), np.array([420.0, 500.0])
    seen: set[int] = set()
    for f in range(30):
        shift = np.array([0.0, 6.0 * f])
        if 10 <= f < 13:
            d = Detections(np.array([[*(a + shift - 50), *(b + shift + 50)]]))
        else:
            d = make_detections([tuple(a + shift), tuple(b + shift)], size=100.0)
        t = tr.update(d, t_s=f / 30)
        seen |= set(t.ids.tolist())
    assert len(seen) == 2


def test_fragments_of_a_plant_never_get_a_second_id():
    # a plant whose leaves the detector sometimes sees as two halves
    cam = Camera.nadir(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    tr = FieldMapTracker(camera=cam)
    seen: set[int] = set()
    for f in range(40):
        c = np.array([400.0, 300.0 + 8.0 * f])
        if f % 3 == 2:
            d = Detections(np.array([[c[0] - 50, c[1] - 50, c[0] - 5, c[1] + 50],
                                     [c[0] + 5, c[1] - 50, c[0] + 50, c[1] + 50]]))
        else:
            d = make_detections([tuple(c)], size=100.0)
        seen |= set(tr.update(d, t_s=f / 30).ids.tolist())
    assert len(seen) == 1


# ---------------------------------------------------------------------------------------- reporting
def test_plants_mostly_outside_the_image_are_tracked_but_not_reported():
    cam = Camera.nadir(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    field = make_field(seed=4)
    dets = detections(ground_truth(field, forward(80)))
    for min_vis in (0.0, 0.25, 0.6):
        tr = FieldMapTracker(camera=cam, report=ReportConfig(min_visibility=min_vis))
        for f in sorted(dets):
            t = tr.update(dets[f])
            vis = t.data["visibility"]
            assert (vis >= min_vis).all()
            w, h = IMAGE_SIZE
            assert (t.xyxy[:, [0, 1]] >= 0).all() and (t.xyxy[:, 2] <= w).all() and (t.xyxy[:, 3] <= h).all()


def test_reported_visibility_follows_the_border():
    cam = Camera.nadir(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    tr = FieldMapTracker(camera=cam, report=ReportConfig(min_visibility=0.0))
    out = []
    for f in range(60):  # one plant sliding out at the bottom
        y = 800.0 + 8.0 * f
        box = np.clip([[350.0, y - 50, 450.0, y + 50]], 0, [810, 1080, 810, 1080])
        d = Detections(box) if box[0, 3] - box[0, 1] > 2 else Detections.empty()
        t = tr.update(d, t_s=f / 30)
        if len(t):
            out.append((f, float(t.data["visibility"][0]), float(min(1.0, max(0.0, (1080 - (y - 50)) / 100)))))
    assert len(out) > 20
    errors = [abs(v - truth) for _, v, truth in out]
    assert np.median(errors) < 0.1


# ---------------------------------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "section, values",
    [
        ("motion", {"max_speed_mps": 0.0}),
        ("motion", {"vo_weight": 1.5}),
        ("association", {"gate_m": -0.1}),
        ("association", {"gate_m": 0.2, "max_gate_m": 0.1}),
        ("association", {"min_inlier_fraction": 0.0}),
        ("lifecycle", {"min_hits": 0}),
        ("report", {"min_visibility": 1.5}),
        ("report", {"offset_smoothing": float("nan")}),
    ],
)
def test_bad_settings_are_refused_by_name(section, values):
    with pytest.raises(ConfigError, match=next(iter(values))):
        from_mapping(FieldMapTrackerConfig, {section: values})


def test_config_groups_build_the_tracker():
    cfg = from_mapping(FieldMapTrackerConfig, {"lifecycle": {"min_hits": 3}, "report": {"min_visibility": 0.1}})
    tr = FieldMapTracker(camera=None, **{k: getattr(cfg, k) for k in ("motion", "association", "lifecycle",
                                                                      "report")})
    assert tr.config.lifecycle.min_hits == 3 and tr.config.report.min_visibility == 0.1
    assert tr.config.association == AssociationConfig() and tr.config.motion == MotionConfig()
    assert isinstance(tr.config.lifecycle, LifecycleConfig)


def test_a_state_of_another_version_is_refused():
    tr = FieldMapTracker()
    tr.update(make_detections([(100.0, 100.0), (400.0, 500.0)]))
    state = tr.state_dict()
    state["version"] = 1
    with pytest.raises(InputError, match="version"):
        FieldMapTracker().load_state_dict(state)
