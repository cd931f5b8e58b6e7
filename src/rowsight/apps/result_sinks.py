"""The results sinks an app can be given: a bag (``--out-bag``) and the Foxglove live view (``--live``).

:class:`ResultSinks` opens both before a run (a bag path that exists, or a port in use, is refused before any
frame is read) and hands each frame's :class:`~rowsight.io.overlay.FrameResults` to them; the builders here
turn an app's per-frame outputs (a tracker's, the spray app's :class:`~rowsight.apps.spray.SprayFrame`) into
one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rowsight.core.detections import Detections
from rowsight.core.rows import RowEstimate
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.io.feed import FeedItem
from rowsight.io.overlay import DriveCommand, FrameResults, ResultSink, nozzle_states, t_ns_of

if TYPE_CHECKING:
    from collections.abc import Callable

    from rowsight.act.spray import Boom
    from rowsight.apps.fertilize import StopRecord
    from rowsight.apps.spray import SprayFrame
    from rowsight.io.bags.source import BagTopics
    from rowsight.io.strips_scene import StripsScene
    from rowsight.nav.navigator import NavStep
    from rowsight.track.metric_map import MetricPlantMap


class ResultSinks(ResultSink):
    """The bag and live-view sinks of one run (either may be absent); call it with each frame's results.

    Args:
        out_bag: A new ``*.mcap`` file or bag folder path (:class:`~rowsight.io.bags.results.BagSink`).
        live_port: Serve the Foxglove live view on this port (0: any free one), on *live_host*.
        live_host: The interface of the live view (127.0.0.1 unless asked otherwise).
        t0_ns: Added to every frame's time (a bag source's absolute time of its first image).

    Raises:
        InputError: The bag path exists or has the wrong suffix; the port is in use.
        RowsightError: ``--live`` without foxglove-sdk.
    """

    def __init__(self, out_bag: str | Path | None = None, live_port: int | None = None,
                 live_host: str = "127.0.0.1", t0_ns: int = 0) -> None:
        self.sinks: list[Any] = []
        self.t0_ns = int(t0_ns)
        self.live: Any = None
        try:  # the view first: a busy port then leaves no bag behind
            if live_port is not None:
                from rowsight.viz.live import LiveView

                self.live = LiveView(port=live_port, host=live_host)
                self.sinks.append(self.live)
            if out_bag is not None:
                from rowsight.io.bags.results import BagSink

                self.sinks.append(BagSink(out_bag))
        except BaseException:
            self.close()
            raise

    def __bool__(self) -> bool:
        return bool(self.sinks)

    def __call__(self, res: FrameResults) -> None:
        if self.t0_ns:
            res = dataclasses.replace(res, t_ns=res.t_ns + self.t0_ns)
        for sink in self.sinks:
            sink(res)

    def close(self) -> None:
        """Close every sink (the bag is finished, the server stopped)."""
        sinks, self.sinks = self.sinks, []
        for sink in sinks:
            sink.close()


def source_t0_ns(source: str | Path, topics: BagTopics | None = None) -> int:
    """The absolute time of a ROS bag source's first image, nanoseconds (``Frame.t_s`` counts from it), so that
    results written back line up with the bag; 0 for other sources (their clock starts at 0)."""
    from rowsight.io.bags import is_bag

    if not is_bag(source):
        return 0
    from rowsight.io.sources import open_source

    with open_source(source, topics=topics) as src:
        return int(getattr(src, "t0_ns", 0))


def tracker_pose(tracker: object) -> Pose2D | None:
    """The robot's field pose of a field-frame tracker after its last update, ``None`` for others."""
    pose = getattr(tracker, "last_pose", None)
    return getattr(pose, "T_field_robot", None)


def feed_results(item: FeedItem, detections: Detections | None = None, class_names: tuple[str, ...] = (),
                 tracks: Tracks | None = None, T_field_robot: Pose2D | None = None) -> FrameResults:
    """One feed item's results (its image, time and odometry) with what the app computed of it."""
    return FrameResults(item.frame, t_ns_of(item.t_s), item.image, detections, class_names, tracks,
                        T_field_robot=T_field_robot, odometry=item.odometry)


def boom_geometry(boom: Boom) -> dict[int, tuple[float, float, float, float]]:
    """Valve number → footprint ``x_robot_m, y_robot_m, length_m, width_m`` of a boom."""
    return {n.index: (n.x_robot_m, n.y_robot_m, n.footprint_length_m, n.footprint_width_m) for n in boom.nozzles}


def spray_results(frame: SprayFrame, boom: Boom) -> FrameResults:
    """The results of one frame of ``rowsight spray``: image, detections, tracks, treated and claimed plants, valve
    states, the robot's field pose."""
    return FrameResults(frame.frame, t_ns_of(frame.t_s), frame.image, frame.detections, tracks=frame.tracks,
                        treated=frame.treated,
                        claimed=frozenset(frame.step.claims) - frame.treated,
                        nozzles=nozzle_states(boom_geometry(boom), frame.open_nozzles),
                        T_field_robot=frame.T_field_robot)


def spray_sink(sinks: ResultSinks, nozzles: str | Path | None = None) -> Callable[[SprayFrame], None] | None:
    """``run_spray``'s ``on_frame`` feeding *sinks* (``None`` when there are none); *nozzles* is the boom YAML
    the run uses (default: the shipped one), for the valve footprints."""
    if not sinks:
        return None
    from rowsight.act.spray import default_boom, load_boom

    boom = default_boom() if nozzles is None else load_boom(nozzles)
    return lambda frame: sinks(spray_results(frame, boom))


def navigate_results(frame: int, t_s: float, image: np.ndarray, T_field_robot: Pose2D, step: NavStep
                     ) -> FrameResults:
    """One step of ``rowsight navigate --sim``: its image with the rows the detector saw, the robot's true field
    pose, the navigator's fused row estimate (heading, offset, confidence, its row-lost alarm) and the steering
    command."""
    s, c = step.state, step.command
    estimate = RowEstimate(s.heading_rad, s.offset_m, s.confidence, s.row_lost_alarm, s.reason, s.heading_sd_rad,
                           s.offset_sd_m)
    return FrameResults(frame, t_ns_of(t_s), image, T_field_robot=T_field_robot, rows=step.observation.rows,
                        row_estimate=estimate, command=DriveCommand(c.v_mps, c.omega_radps, c.stop, c.reason))


def fertilize_results(stop: StopRecord, scene: StripsScene, plant_map: MetricPlantMap, fate: dict[int, str]
                      ) -> FrameResults:
    """One stop of ``rowsight fertilize``: its image, the characterised plants (as detections, and as tracks
    with the map's ids and field positions when the ids are distinct), the plants fertilized so far and the
    robot's field pose."""
    frame, plants = scene.frames[stop.index], stop.plants
    ids = np.asarray(stop.run_ids, dtype=np.int64)
    tracks = None
    if len(np.unique(ids)) == len(ids) == len(plants):
        rows = plant_map.rows(ids.tolist())
        tracks = Tracks(ids, plants.detections.xyxy, det_index=np.arange(len(ids)),
                        xy_field_m=plant_map.xy_field_m[rows].reshape(-1, 2), class_ids=plants.class_ids,
                        data={"radius_m": plant_map.radius_m[rows]})
    treated = frozenset(pid for pid, what in fate.items() if what == "fertilized")
    image = np.ascontiguousarray(scene.load(stop.index).rgb[:, :, ::-1])  # RGB → BGR
    return FrameResults(stop.index + 1, t_ns_of(frame.t_s), image, plants.detections, tuple(plants.class_names),
                        tracks, treated, T_field_robot=frame.T_field_robot)
