"""``rowsight weed``'s results for the sinks (``--out-bag``, ``--live``): the plan over the top image, then the
gantry over its cycle.

The first :class:`~rowsight.io.overlay.FrameResults` holds the top camera's image, the plants as detections
(``crop``/``weed``) and the plan's overlay: plant boxes (crops red, weeds green, excluded weeds yellow), the
crop keep-outs (their top faces' image bounds, labelled ``keep-out #id``) and the pick points (dots). The
gantry follows as one :class:`~rowsight.io.overlay.GantryState` per step of the cycle's clock: at every state
change of a target (its state machine's trace), every grip, and every *sample_s* seconds between them, with
the tool tip where the executed path (``path.csv``) had it then. Times are the gantry's clock (simulated on the
simulated gantry: the cycle runs faster than real time, so :func:`paced` replays it at the clock's pace for a
live view), shifted by the run's earlier invocations as ``path.csv`` is.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rowsight.io.overlay import GREEN, RED, YELLOW, FrameResults, GantryState, Overlay, rgba, t_ns_of
from rowsight.io.weeding_run import keep_out_top_m

if TYPE_CHECKING:
    from rowsight.act.weeding import CycleResult
    from rowsight.core.camera import Camera
    from rowsight.core.plants import Plants
    from rowsight.io.weeding_scene import WeedingScene

#: Plan overlay colours, RGBA (as ``overlay.png``: crops red, weeds green, excluded weeds yellow).
CROP_RGBA, WEED_RGBA, EXCLUDED_RGBA = rgba(RED), rgba(GREEN), rgba(YELLOW)
#: A crop keep-out's outline, RGBA.
KEEP_OUT_RGBA = (1.0, 0.4, 0.4, 0.8)
#: Time between gantry states between the cycle's events, seconds of its clock.
SAMPLE_S = 0.1
#: Target states that are not "being worked on".
IDLE_STATES = frozenset({"pending", "done", "skipped", "failed", "safe_stop"})


def plan_overlay(camera: Camera, plants: Plants, doc: Mapping[str, Any]) -> Overlay:
    """The plan over the top image (pixels): plant boxes by class, keep-outs, pick points.

    Args:
        camera: The top camera (maps the gantry frame to its pixels).
        plants: The patch's plants (their boxes).
        doc: ``plan.json``'s content (``targets``, ``excluded``, ``keep_out``).
    """
    excluded = {int(e["plant_id"]) for e in doc.get("excluded", [])}
    rgba = [CROP_RGBA if crop else EXCLUDED_RGBA if int(pid) in excluded else WEED_RGBA
            for pid, crop in zip(plants.ids, plants.is_crop, strict=True)]
    labels = [f"{'crop' if crop else 'weed'} #{int(pid)}" for pid, crop in zip(plants.ids, plants.is_crop, strict=True)]
    boxes = [np.asarray(plants.detections.xyxy, dtype=np.float64).reshape(-1, 4)]
    for k in doc.get("keep_out", []):
        uv = camera.project(keep_out_top_m(k))
        if np.all(np.isfinite(uv)):
            boxes.append(np.concatenate([uv.min(axis=0), uv.max(axis=0)]).reshape(1, 4))
            rgba.append(KEEP_OUT_RGBA)
            labels.append(f"keep-out #{int(k['plant_id'])}")
    picks = np.array([t["pick_xyz_m"] for t in doc.get("targets", [])], dtype=np.float64).reshape(-1, 3)
    dots = camera.project(picks)
    xyxy = np.concatenate(boxes)
    return Overlay(xyxy, np.array(rgba, dtype=np.float64).reshape(-1, 4), tuple(labels),
                   np.zeros(len(xyxy), dtype=bool), dots[np.all(np.isfinite(dots), axis=1)])


def _event_times(cycle: CycleResult, sample_s: float) -> NDArray[np.float64]:
    path = cycle.path
    t_end = float(path[-1, 0])
    grid = np.arange(float(path[0, 0]), t_end, sample_s)
    grips = path[1:, 0][np.diff(path[:, 4]) != 0]
    traces = [t for o in cycle.outcomes for _, t in o.trace]
    times = np.concatenate([grid, [t_end], grips, np.asarray(traces, dtype=np.float64)])
    return np.unique(np.clip(times, float(path[0, 0]), t_end))


def _state_at(trace: Sequence[tuple[str, float]], final: str, t_s: float) -> str:
    """A target's state at *t_s*: the last state its trace entered by then (``pending`` before; *final*
    for a target settled by an earlier invocation, which has no trace)."""
    if not trace:
        return final
    entered = [s for s, t in trace if t <= t_s + 1e-12]
    return entered[-1] if entered else "pending"


def gantry_states(cycle: CycleResult, pick_xyz_m: Mapping[int, Sequence[float]], sample_s: float = SAMPLE_S
                  ) -> list[tuple[float, GantryState]]:
    """The gantry over one invocation's cycle: ``(t_s, state)`` at its events and every *sample_s* seconds.

    Args:
        cycle: The cycle's result (its executed path and each target's state trace).
        pick_xyz_m: Plant id → planned pick point (gantry frame, metres); a target missing here uses the point
            it was picked at, else NaN.
        sample_s: Time between states between events, seconds.

    Returns:
        ``(t_s, GantryState)`` in time order (empty without a path); each state lists the targets whose state
        changed since the previous one.
    """
    path = cycle.path
    if not len(path):
        return []
    outcomes = cycle.outcomes
    ids = np.array([o.plant_id for o in outcomes], dtype=np.int64)
    nan3 = (np.nan, np.nan, np.nan)
    xyz = np.array([pick_xyz_m.get(o.plant_id, o.pick_xyz_m or nan3) for o in outcomes],
                   dtype=np.float64).reshape(-1, 3)
    out: list[tuple[float, GantryState]] = []
    before: list[str] | None = None
    for t in _event_times(cycle, sample_s):
        tool = tuple(float(np.interp(t, path[:, 0], path[:, i])) for i in (1, 2, 3))
        closed = bool(path[max(0, int(np.searchsorted(path[:, 0], t, side="right")) - 1), 4])
        states = [_state_at(o.trace, o.state.value, float(t)) for o in outcomes]
        changed = np.array([before is None or s != b for s, b in zip(states, before or states, strict=True)],
                           dtype=bool)
        before = states
        active = next((k for k, s in enumerate(states) if s not in IDLE_STATES), -1)
        out.append((float(t), GantryState(
            (tool[0], tool[1], tool[2]), closed, int(ids[active]) if active >= 0 else -1,
            states[active] if active >= 0 else "", ids[changed], xyz[changed],
            tuple(s for s, c in zip(states, changed, strict=True) if c))))
    return out


def weeding_results(scene: WeedingScene, plants: Plants, doc: Mapping[str, Any], cycle: CycleResult | None,
                    t0_s: float = 0.0, sample_s: float = SAMPLE_S) -> Iterator[FrameResults]:
    """A weeding run's results, in time order (module docs).

    Args:
        scene: The patch (the top camera's image and calibration).
        plants: What perception found.
        doc: ``plan.json``'s content.
        cycle: The cycle's result (``None``: planned only: the plan's frame alone).
        t0_s: The clock of this invocation's start (earlier invocations' end, as in ``path.csv``), seconds.
        sample_s: Time between gantry states between the cycle's events, seconds.
    """
    picks = {int(t["plant_id"]): t["pick_xyz_m"] for t in doc.get("targets", [])}
    states = gantry_states(cycle, picks, sample_s) if cycle is not None else []
    first = FrameResults(1, t_ns_of(t0_s + (states[0][0] if states else 0.0)), scene.top.bgr,
                         plants.detections, tuple(plants.class_names),
                         overlay=plan_overlay(scene.top.camera, plants, doc),
                         gantry=states[0][1] if states else None)
    yield first
    for k, (t, state) in enumerate(states[1:], start=2):
        yield FrameResults(k, t_ns_of(t0_s + t), gantry=state)


def paced(sink: Callable[[FrameResults], None], speed: float = 1.0,
          clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep
          ) -> Callable[[FrameResults], None]:
    """*sink*, called no sooner than its results' times say (relative to the first, at *speed* × real time):
    a simulated cycle, which runs faster than real time, replayed for a live view."""
    start: list[float] = []

    def call(res: FrameResults) -> None:
        now = clock()
        if not start:
            start.extend((now, res.t_ns / 1e9))
        wait = start[0] + (res.t_ns / 1e9 - start[1]) / speed - now
        if wait > 0:
            sleep(wait)
        sink(res)

    return call
