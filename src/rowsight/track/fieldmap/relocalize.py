"""Global re-localisation: find where the current detections sit in the plant map.

Used when the pose is uncertain (the robot left the row and came back, odometry was lost, the process
restarted). Plant rows are nearly periodic, so a match one plant spacing away is almost as good as the
right one; the search therefore scores every hypothesis by inliers *and* residuals, and refuses to
decide when a rival hypothesis away from the best one is as good (an ambiguous result, not a guess).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rowsight.core.transforms import Pose2D
from rowsight.track.registration import fit_rigid_2d


@dataclass(frozen=True)
class Relocalization:
    """Outcome of :func:`relocalize`.

    Attributes:
        ok: A unique, well-supported pose was found.
        T_field_robot: The pose (the prior when not ok).
        inliers: Detections that landed on a map plant.
        runner_up: Inliers of the best rival hypothesis (away from the winner).
        reason: Why it failed ("" when ok): ``"no map nearby"``, ``"too few detections"``,
            ``"ambiguous"``, ``"weak"``.
    """

    ok: bool
    T_field_robot: Pose2D
    inliers: int = 0
    runner_up: int = 0
    reason: str = ""


def relocalize(
    det_robot_m: NDArray[np.float64],
    map_xy_field_m: NDArray[np.float64],
    prior: Pose2D,
    search_radius_m: float,
    tol_m: float = 0.02,
    yaw_offsets_rad: tuple[float, ...] = (0.0,),
    min_inliers: int = 3,
    min_fraction: float = 0.6,
) -> Relocalization:
    """Search translations (and a few yaw offsets) around *prior* aligning detections with map plants.

    Args:
        det_robot_m: ``(K, 2)`` detection ground points in the robot frame (unclipped boxes only).
        map_xy_field_m: ``(M, 2)`` map plant positions in the field frame.
        prior: Predicted ``T_field_robot``.
        search_radius_m: Largest translation error considered. Raising it finds the robot after longer
            blind stretches but makes periodic aliasing likelier.
        tol_m: A detection within this distance of a map plant is an inlier.
        yaw_offsets_rad: Yaw offsets tried around the prior's yaw.
        min_inliers: Fewest inliers to accept.
        min_fraction: Fewest inliers as a fraction of the detections to accept.
    """
    K = len(det_robot_m)
    if K < 2:
        return Relocalization(False, prior, reason="too few detections")
    centre = np.array([prior.x_m, prior.y_m])
    near = np.flatnonzero(np.linalg.norm(map_xy_field_m - centre, axis=1) < search_radius_m + 1.5)
    if len(near) == 0:
        return Relocalization(False, prior, reason="no map nearby")
    m = map_xy_field_m[near]
    tree = cKDTree(m)
    best: tuple[float, int, Pose2D, NDArray[np.int64]] | None = None
    hyps: list[tuple[float, int, NDArray[np.float64]]] = []
    for dyaw in yaw_offsets_rad:
        yaw = prior.yaw_rad + dyaw
        q = Pose2D(0.0, 0.0, yaw).apply(det_robot_m)  # rotated detections (K,2)
        t = (m[None, :, :] - q[:, None, :]).reshape(-1, 2)  # candidate translations (K*M, 2)
        t = t[np.linalg.norm(t - centre, axis=1) <= search_radius_m]
        if len(t) == 0:
            continue
        pts = (q[None, :, :] + t[:, None, :]).reshape(-1, 2)
        d, idx = tree.query(pts, distance_upper_bound=tol_m)
        d = d.reshape(len(t), K)
        inl = np.isfinite(d)
        count = inl.sum(axis=1)
        resid = np.where(inl, d, tol_m).sum(axis=1)
        score = count - resid / (tol_m * K + 1e-12) * 0.5
        for k in np.argsort(-score)[:50]:
            hyps.append((float(score[k]), int(count[k]), t[k]))
        k = int(np.argmax(score))
        if best is None or score[k] > best[0]:
            matched = idx.reshape(len(t), K)[k]
            best = (float(score[k]), int(count[k]), Pose2D(float(t[k, 0]), float(t[k, 1]), yaw), matched)
    if best is None:
        return Relocalization(False, prior, reason="no map nearby")
    score, count, pose, matched = best
    rivals = [c for s, c, t in hyps if np.linalg.norm(t - np.array([pose.x_m, pose.y_m])) > 3 * tol_m]
    runner = max(rivals) if rivals else 0
    if count < max(min_inliers, math.ceil(min_fraction * K)):
        return Relocalization(False, prior, count, runner, "weak")
    if runner >= count:
        return Relocalization(False, prior, count, runner, "ambiguous")
    ok = matched < len(m)
    refined = fit_rigid_2d(det_robot_m[ok], m[matched[ok]], allow_rotation=int(ok.sum()) >= 3)
    return Relocalization(True, refined, count, runner, "")
