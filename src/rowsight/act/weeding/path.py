"""Tool paths between the stops of a pick: per-segment travel heights, combined moves, the safe fallback.

A pick stops the tool three times — at the **approach point** above the weed (the wrist capture), at the
**pick point** (the grasp) and **over a bin** (the release: stop, open, go; never while moving). Everything
between two stops is a **leg**, planned here (:func:`plan_leg`) by the plan and, at run time, by the state
machine and the cycle (so the estimate is the executed path whenever the wrist does not move the target).

**Heights.** A level move over the ground segment ``a → b`` only has to clear the crop keep-outs that
segment passes over (each grown by ``gripper_radius_m`` in x and y): its **floor** is
``max(safe_z_m, tallest such keep-out top + TRAVEL_CLEARANCE_M)`` (:func:`segment_floor`), never below
``safe_z_m`` (the configured minimum clearance). A carried weed hangs ``carry_margin_m`` below the jaws, so
a carrying leg's floor, and every check of it, is ``carry_margin_m`` higher. Other stops:

* approach point: :func:`approach_height` — above the weed's top by ``approach_clearance_m``, high enough
  for the wrist camera (its near range limit ``wrist_range_m[0]`` to the plant's top), never below
  ``safe_z_m``;
* after the grasp the weed is pulled **straight up** to :func:`lift_height` (the approach height plus
  ``carry_margin_m``: the hanging weed is then where the empty jaws were);
* over a bin: from :func:`bin_height` up (bins are outside the workspace and below the lowest travel
  height, so no descent is needed: the tool stops there, opens and goes; ``drop_z_m`` still adds its
  descent and climb).

**Candidates.** For a leg ``s → e`` with floor ``f`` the candidates are the direct move ``[s, e]`` (a
straight 3-D segment: descend, or climb, while travelling), ``[s, (s.xy, f), e]`` (climb, then a straight
segment down to the end), ``[s, (e.xy, f), e]`` (a straight segment to above the end, then vertical) and
the safe path ``[s, (s.xy, f), (e.xy, f), e]`` (up, over, down) — each also with ``f`` replaced by the
higher end's height when that is above the floor (level, then vertical); the fastest candidate whose every
move is clear is used (:func:`move_clear`). A move is clear when its straight segment misses every keep-out
(grown by the jaw radius, raised by ``TRAVEL_CLEARANCE_M``, and by ``carry_margin_m`` when carrying) **and**
its ruckig trajectory provably stays on that segment: ruckig's exact position extrema show no overshoot past
either end, and the trajectory sampled every :data:`CHECK_SAMPLE_S` is on the segment (within
:data:`LINE_TOL_M`) and outside every such box. (:mod:`.motion` moves along the line on purpose: ruckig's
own 3-axis synchronisation falls back from phase to time synchronisation on some moves and then bends off
the segment by millimetres; a move that failed these checks would be refused and the leg would fall back
to the next candidate.) The safe path is clear by construction when both ends are in clear columns (a
keep-out reaches from below the z travel up to its top, so a vertical move outside its footprint never
meets it, and the level move is above every box the segment passes over).

**Free heights.** Two stops have a free height: the capture (between :func:`approach_height` and
:func:`capture_ceiling`) and the lift (at least :func:`lift_height`). :class:`LegPlanner` tries the lowest
one and the lowest from which a single straight move is clear (:func:`direct_bound`, exact: the height
along a segment is linear) and keeps the cheaper, the vertical move at the weed included. The bins' heights
are searched upwards from the lowest carrying height (:func:`rowsight.act.weeding.plan.bin_heights`): a
higher bin lets the carrying move start low and climb while it travels.

**Why the whole tool is checked by its tip.** Every keep-out reaches from below the z travel to its top
(it is closed downwards) and everything of the gripper is above the tip within ``gripper_radius_m`` of its
axis; a carried weed hangs at most ``carry_margin_m`` below the tip. So a tip path clear of the grown box,
shifted down by what hangs below the tip, keeps the gripper body and the weed clear too — for any segment,
level, vertical or slanted.

**No blending.** The installed ruckig (community edition, 0.19) plans intermediate waypoints only through
its cloud API, so every move is rest-to-rest; only the fallback candidates have via points, and the stops
of a pick (capture, grasp, release) need the tool at rest anyway. The one junction that could blend — the
top of the lift into the carrying move — would need a driver that streams a non-stop move (the
:class:`~rowsight.act.weeding.gantry.GantryDriver` protocol and the simulated gantry stop after every
``move_to`` + ``wait``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.motion import MotionModel, Move
from rowsight.act.weeding.picks import TRAVEL_CLEARANCE_M, KeepOut, PickTarget, segment_hits_box

#: Sample step of the trajectory check, seconds (the straight segment is tested continuously and ruckig's
#: exact position extrema prove the trajectory never leaves it; the samples check the executed positions).
CHECK_SAMPLE_S = 0.02
#: Largest distance of a sampled trajectory point from its straight segment, metres.
LINE_TOL_M = 1e-6
#: Boundary slack of the clearance test (a level move exactly at its floor is clear), metres.
EPS_M = 1e-9


@dataclass(frozen=True)
class Leg:
    """The moves between two stops.

    Attributes:
        points: ``(K, 3)`` tool-tip points, the start first and the end last (``K - 1`` rest-to-rest moves).
        duration_s: Seconds of the moves.
        kind: ``"direct"``, ``"climb-slant"``, ``"slant-vertical"`` or ``"up-over-down"`` (module docs).
    """

    points: NDArray[np.float64]
    duration_s: float
    kind: str

    @property
    def combined(self) -> bool:
        """The leg is one straight move (it descends or climbs while travelling)."""
        return self.kind == "direct"


def target_top(target: PickTarget) -> float:
    """The weed's top: the pick point is half its height above the soil."""
    return float(target.xyz_m[2]) + 0.5 * float(target.height_m)


def approach_height(target: PickTarget, config: GantryConfig) -> float:
    """Tool-tip z of the wrist capture above *target* (module docs), at most ``z_max_m``."""
    top = target_top(target)
    near = config.wrist_range_m[0] - config.wrist_camera_offset_m[2]  # camera at least its near range above the top
    z = max(config.safe_z_m, top + config.approach_clearance_m, top + near)
    return float(min(z, config.z_max_m))


def lift_height(approach_z: float, config: GantryConfig) -> float:
    """Lowest tool-tip z the pulled weed is lifted to, straight up: the (lowest) approach height plus
    ``carry_margin_m``."""
    return float(min(approach_z + config.carry_margin_m, config.z_max_m))


def bin_height(config: GantryConfig, lift_points: ArrayLike = (), bin_xy: ArrayLike | None = None,
               boxes: tuple[KeepOut, ...] = ()) -> float:
    """Tool-tip z over a bin: the lowest carrying height (``safe_z_m + carry_margin_m``), raised to the
    carrying floor of every leg from the ``(K, 3)`` *lift_points* to the bin at *bin_xy* (so that no leg has
    to come down to the bin and the next climb back up: one height per bin keeps the tour's costs exact)."""
    z = config.safe_z_m + config.carry_margin_m
    if bin_xy is not None:
        for p in np.asarray(lift_points, dtype=np.float64).reshape(-1, 3):
            z = max(z, segment_floor(p[:2], bin_xy, boxes, config, carry=True))
    return float(min(z, config.z_max_m))


def capture_ceiling(target_xyz: ArrayLike, height_m: float, config: GantryConfig) -> float:
    """Highest approach height from which the wrist camera still has the soil around the weed in range."""
    soil = float(np.asarray(target_xyz, dtype=np.float64)[2]) - 0.5 * float(height_m)
    return float(min(config.z_max_m, soil + config.wrist_range_m[1] - config.wrist_camera_offset_m[2]))


class LegPlanner:
    """:func:`plan_leg` with a memo, and the two legs whose free end height is chosen with them.

    * :meth:`approach`: from anywhere to above a weed, the capture height free in ``[lowest, ceiling]``;
    * :meth:`lift`: from the grasp, straight up to a free height (at least the lowest lift height), then the
      carrying leg to a bin.

    Each tries the lowest height and the lowest height from which one straight move is clear
    (:func:`direct_bound`), and keeps the cheaper in seconds, the vertical move at the weed included: a
    slanted move that ends (or starts) a little higher beats an extra rest-to-rest stop on the slow z axis.
    """

    def __init__(self, boxes: tuple[KeepOut, ...], config: GantryConfig, motion: MotionModel) -> None:
        self.boxes, self.config, self.motion = boxes, config, motion
        self._memo: dict[tuple[tuple[float, ...], tuple[float, ...], bool], Leg | None] = {}

    def __call__(self, start: ArrayLike, end: ArrayLike, carry: bool = False) -> Leg | None:
        s = tuple(float(v) for v in np.asarray(start, dtype=np.float64).reshape(3))
        e = tuple(float(v) for v in np.asarray(end, dtype=np.float64).reshape(3))
        key = (s, e, bool(carry))
        if key not in self._memo:
            self._memo[key] = plan_leg(s, e, self.boxes, self.config, self.motion, carry)
        return self._memo[key]

    def approach(self, start: ArrayLike, pick_xyz: ArrayLike, lowest_z: float,
                 ceiling_z: float) -> tuple[Leg, float, float] | None:
        """``(leg, capture z, seconds of the leg and the descent from there to the pick point)``, or ``None``."""
        s = np.asarray(start, dtype=np.float64).reshape(3)
        x, y, zp = (float(v) for v in np.asarray(pick_xyz, dtype=np.float64).reshape(3))
        zd = direct_bound(s, (x, y), self.boxes, self.config, carry=False, vary_end=True)
        best: tuple[Leg, float, float] | None = None
        for z in sorted({lowest_z, max(lowest_z, zd)}):
            if z > max(ceiling_z, lowest_z) + 1e-12:
                continue
            leg = self(s, (x, y, z))
            if leg is None:
                continue
            cost = leg.duration_s + self.motion.duration((x, y, z), (x, y, zp))
            if best is None or cost < best[2] - 1e-12:
                best = (leg, float(z), float(cost))
        return best

    def lift(self, pick_xyz: ArrayLike, lowest_z: float, end: ArrayLike) -> tuple[Leg, float, float] | None:
        """``(carrying leg, lift z, seconds of the lift and the leg)`` from the grasp at *pick_xyz*, or ``None``."""
        x, y, zp = (float(v) for v in np.asarray(pick_xyz, dtype=np.float64).reshape(3))
        e = np.asarray(end, dtype=np.float64).reshape(3)
        zd = direct_bound(e, (x, y), self.boxes, self.config, carry=True, vary_end=False)
        best: tuple[Leg, float, float] | None = None
        for z in sorted({lowest_z, max(lowest_z, zd)}):
            if z > self.config.z_max_m + 1e-12:
                continue
            leg = self((x, y, z), e, carry=True)
            if leg is None:
                continue
            cost = self.motion.duration((x, y, zp), (x, y, z)) + leg.duration_s
            if best is None or cost < best[2] - 1e-12:
                best = (leg, float(z), float(cost))
        return best


def direct_bound(fixed: ArrayLike, free_xy: ArrayLike, boxes: tuple[KeepOut, ...], config: GantryConfig,
                 carry: bool, vary_end: bool) -> float:
    """Lowest height of the free end (at *free_xy*) at which the straight segment between it and *fixed* passes
    over every keep-out its ground track crosses (jaw radius, travel clearance and, carrying, the margin):
    the segment's height is linear along it, so each crossed box bounds it at the box's entry and exit.
    ``inf`` when no height works (the fixed end is below a box it stands over). With *vary_end* the segment
    runs fixed → free, else free → fixed."""
    f = np.asarray(fixed, dtype=np.float64).reshape(3)
    q = np.asarray(free_xy, dtype=np.float64).reshape(2)
    a_xy, b_xy = (f[:2], q) if vary_end else (q, f[:2])
    raise_m = TRAVEL_CLEARANCE_M + (config.carry_margin_m if carry else 0.0)
    zf = float(f[2])
    bound = -math.inf
    for box in boxes:
        span = _xy_span(a_xy, b_xy, box, config.gripper_radius_m)
        if span is None:
            continue
        top = box.hi[2] + raise_m
        for tau in span:
            w_free = tau if vary_end else 1.0 - tau  # weight of the free end at this point of the segment
            if w_free <= 1e-12:
                if zf <= top:
                    return math.inf
                continue
            bound = max(bound, (top - (1.0 - w_free) * zf) / w_free)
    return float(bound + 1e-6) if math.isfinite(bound) else -math.inf


def _xy_span(a: ArrayLike, b: ArrayLike, box: KeepOut, r_m: float) -> tuple[float, float] | None:
    """``(t0, t1)`` of the ground segment *a* → *b* inside the footprint of *box* grown by *r_m*, or ``None``."""
    p, q = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    lo = (box.lo[0] - r_m, box.lo[1] - r_m)
    hi = (box.hi[0] + r_m, box.hi[1] + r_m)
    t0, t1 = 0.0, 1.0
    for k in range(2):
        d = q[k] - p[k]
        if abs(d) < 1e-15:
            if p[k] < lo[k] or p[k] > hi[k]:
                return None
            continue
        ta, tb = (lo[k] - p[k]) / d, (hi[k] - p[k]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return t0, t1


def _xy_hits(a: ArrayLike, b: ArrayLike, box: KeepOut, r_m: float) -> bool:
    """Whether the ground segment *a* → *b* meets the footprint of *box* grown by *r_m*."""
    pa, pb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return segment_hits_box((pa[0], pa[1], 0.0), (pb[0], pb[1], 0.0), (box.lo[0] - r_m, box.lo[1] - r_m, -1.0),
                            (box.hi[0] + r_m, box.hi[1] + r_m, 1.0))


def segment_floor(a_xy: ArrayLike, b_xy: ArrayLike, boxes: tuple[KeepOut, ...], config: GantryConfig,
                  carry: bool = False) -> float:
    """Lowest tool-tip z of a level move over the ground segment *a_xy* → *b_xy*: over every keep-out it passes
    (jaw radius included) by ``TRAVEL_CLEARANCE_M``, never below ``safe_z_m``; ``carry_margin_m`` more when
    carrying. May exceed ``z_max_m`` (then the segment cannot be flown level)."""
    z = config.safe_z_m
    for box in boxes:
        if box.hi[2] + TRAVEL_CLEARANCE_M > z and _xy_hits(a_xy, b_xy, box, config.gripper_radius_m):
            z = box.hi[2] + TRAVEL_CLEARANCE_M
    return float(z + (config.carry_margin_m if carry else 0.0))


def _line_offset(samples: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Largest distance of the ``(K, 3)`` *samples* from the segment *a* → *b*."""
    d = b - a
    n2 = float(d @ d)
    if n2 == 0.0:
        return float(np.abs(samples - a).max(initial=0.0))
    t = np.clip((samples - a) @ d / n2, 0.0, 1.0)
    return float(np.linalg.norm(samples - (a + np.outer(t, d)), axis=1).max(initial=0.0))


def move_clear(move: Move, boxes: tuple[KeepOut, ...], config: GantryConfig, raise_m: float) -> bool:
    """Whether one planned move keeps the tool out of every keep-out grown by the jaw radius and raised by
    *raise_m*: its straight segment (continuous slab test), its ruckig trajectory's exact extent along the
    segment (no overshoot past either end), and the trajectory sampled every :data:`CHECK_SAMPLE_S` (on the
    segment within :data:`LINE_TOL_M`, outside every box)."""
    a, b = np.asarray(move.start, dtype=np.float64), np.asarray(move.end, dtype=np.float64)
    r = config.gripper_radius_m
    grown = [(np.array([k.lo[0] - r, k.lo[1] - r, k.lo[2]]), np.array([k.hi[0] + r, k.hi[1] + r,
                                                                         k.hi[2] + raise_m - EPS_M])) for k in boxes]
    if any(segment_hits_box(a, b, lo, hi) for lo, hi in grown):
        return False
    if move.trajectory is None:
        return True
    lo_s, hi_s = move.progress_range()
    if lo_s < -LINE_TOL_M or hi_s > move.length_m + LINE_TOL_M:
        return False  # overshoot: the tool would leave its segment
    pts = move.sample(CHECK_SAMPLE_S)[:, 1:]
    if _line_offset(pts, a, b) > LINE_TOL_M:
        return False
    return not any(np.all((pts >= lo) & (pts <= hi), axis=1).any() for lo, hi in grown)


def plan_leg(start: ArrayLike, end: ArrayLike, boxes: tuple[KeepOut, ...], config: GantryConfig,
             motion: MotionModel, carry: bool = False) -> Leg | None:
    """The fastest clear leg from *start* to *end* (``(3,)`` each; module docs), or ``None`` when no candidate
    is clear (an end inside a keep-out column, or a floor above ``z_max_m``).

    Args:
        carry: The jaws hold a weed (floor and checks ``carry_margin_m`` higher).
    """
    s = np.asarray(start, dtype=np.float64).reshape(3)
    e = np.asarray(end, dtype=np.float64).reshape(3)
    raise_m = TRAVEL_CLEARANCE_M + (config.carry_margin_m if carry else 0.0)
    f = segment_floor(s[:2], e[:2], boxes, config, carry)
    cands: list[tuple[str, list[NDArray[np.float64]]]] = [("direct", [s, e])]
    if f <= config.z_max_m + 1e-12:
        for h in sorted({max(f, s[2]), max(f, e[2])}):
            up, over = np.array([s[0], s[1], h]), np.array([e[0], e[1], h])
            if s[2] < h:
                cands.append(("climb-slant", [s, up, e]))
            if e[2] < h:
                cands.append(("slant-vertical", [s, over, e]))
            if s[2] < h and e[2] < h:
                cands.append(("up-over-down", [s, up, over, e]))
    scored = []
    for kind, pts in cands:
        moves = [motion.move(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
        scored.append((sum(m.duration_s for m in moves), len(pts), kind, pts, moves))
    for dur, _, kind, pts, moves in sorted(scored, key=lambda c: (c[0], c[1])):
        if all(move_clear(m, boxes, config, raise_m) for m in moves):
            return Leg(np.vstack(pts), float(dur), kind)
    return None


def leg_seconds(leg: Leg | None) -> float:
    """Seconds of *leg* (``inf`` for no leg)."""
    return math.inf if leg is None else leg.duration_s


def approach_to(legs: LegPlanner, start: ArrayLike, target: PickTarget) -> tuple[Leg, float, float] | None:
    """:meth:`LegPlanner.approach` to *target* from *start*: the capture height between
    :func:`approach_height` and :func:`capture_ceiling`."""
    cfg = legs.config
    return legs.approach(start, target.xyz_m, approach_height(target, cfg),
                         capture_ceiling(target.xyz_m, target.height_m, cfg))


def lift_from(legs: LegPlanner, target: PickTarget, pick_xyz: ArrayLike, end: ArrayLike
              ) -> tuple[Leg, float, float] | None:
    """:meth:`LegPlanner.lift` of *target* grasped at *pick_xyz* (its planned point, or the wrist's) to *end*:
    at least :func:`lift_height` above the approach height of either point."""
    cfg = legs.config
    p = tuple(float(v) for v in np.asarray(pick_xyz, dtype=np.float64).reshape(3))
    za = max(approach_height(target, cfg), approach_height(replace(target, xyz_m=p), cfg))
    return legs.lift(p, lift_height(za, cfg), end)
