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


def register_local(
    det_robot_m: NDArray[np.float64],
    map_xy_field_m: NDArray[np.float64],
    prior: Pose2D,
    sigma_m: float,
    search_radius_m: float,
    tol_m: float = 0.02,
    min_inliers: int = 3,
    min_fraction: float = 0.5,
    margin: float = 1.0,
) -> Relocalization:
    """Local search for the translation aligning detections with the map, weighted by a Gaussian prior.

    Used when the motion since the last frame is uncertain but bounded (start of a run, fast motion, a few
    missed frames). Every pairing of a detection with a map plant within *search_radius_m* of the prior
    proposes a translation; each is scored by a soft count of the detections landing on map plants
    (``exp(−d²/2 tol²)``) minus the prior's penalty ``½ (|t − prior| / sigma_m)²``, so of two equally
    supported alignments the nearer to the prediction wins, and a far one must be clearly better. The best is
    refined by two steps of weighted mean shift. Refused as ``"ambiguous"`` when a rival more than ``3 tol``
    away scores within *margin* of the best, and as ``"weak"`` with too few inliers (within ``2 tol``).

    Args:
        det_robot_m: ``(K, 2)`` detection ground points, robot frame (unclipped boxes only).
        map_xy_field_m: ``(M, 2)`` map plant positions, field frame.
        prior: Predicted ``T_field_robot`` (its heading is kept).
        sigma_m: Standard deviation (m) of the prediction's translation; larger → the prior matters less.
        search_radius_m: Largest translation error considered.
        tol_m: Expected distance (m) between a detection and its plant's mapped position; larger tolerates
            noisier detectors and admits more rival alignments.
        min_inliers: Fewest inliers to accept (every detection, when there are fewer).
        min_fraction: Fewest inliers as a fraction of the detections to accept.
        margin: Score margin (soft inliers) the best must keep over any rival.
    """
    K = len(det_robot_m)
    if K < 2:
        return Relocalization(False, prior, reason="too few detections")
    centre = np.array([prior.x_m, prior.y_m])
    q = Pose2D(0.0, 0.0, prior.yaw_rad).apply(det_robot_m)
    near = np.flatnonzero(np.linalg.norm(map_xy_field_m - (centre + q.mean(axis=0)), axis=1)
                          < search_radius_m + float(np.max(np.linalg.norm(q - q.mean(axis=0), axis=1))) + 0.1)
    if len(near) == 0:
        return Relocalization(False, prior, reason="no map nearby")
    m = map_xy_field_m[near]
    tree = cKDTree(m)
    t = (m[None, :, :] - q[:, None, :]).reshape(-1, 2)
    t = np.vstack([centre, t[np.linalg.norm(t - centre, axis=1) <= search_radius_m]])
    d, _ = tree.query((q[None, :, :] + t[:, None, :]).reshape(-1, 2), distance_upper_bound=3.0 * tol_m)
    d = d.reshape(len(t), K)
    soft = np.where(np.isfinite(d), np.exp(-0.5 * (np.where(np.isfinite(d), d, 0.0) / tol_m) ** 2), 0.0)
    penalty = 0.5 * (np.linalg.norm(t - centre, axis=1) / max(sigma_m, 1e-6)) ** 2
    score = soft.sum(axis=1) - penalty
    k = int(np.argmax(score))
    best = t[k]
    for _ in range(2):  # mean shift towards the matched plants
        dd, idx = tree.query(q + best, distance_upper_bound=3.0 * tol_m)
        ok = np.isfinite(dd)
        if not ok.any():
            break
        w = np.exp(-0.5 * (dd[ok] / tol_m) ** 2)
        best = best + ((m[idx[ok]] - (q[ok] + best)) * w[:, None]).sum(axis=0) / w.sum()
    dd, idx = tree.query(q + best, distance_upper_bound=2.0 * tol_m)
    inl = np.isfinite(dd)
    n_in = int(inl.sum())
    far = np.linalg.norm(t - best, axis=1) > 3.0 * tol_m
    runner = float(score[far].max()) if far.any() else -np.inf
    best_score = float(score[k])
    if n_in < max(min(min_inliers, K), math.ceil(min_fraction * K)):  # a view of two plants needs both
        return Relocalization(False, prior, n_in, int(max(runner, 0)), "weak")
    if runner > best_score - margin:
        return Relocalization(False, prior, n_in, int(max(runner, 0)), "ambiguous")
    return Relocalization(True, Pose2D(float(best[0]), float(best[1]), prior.yaw_rad), n_in,
                          int(max(runner, 0)), "")


def relocalize_any_heading(
    det_robot_m: NDArray[np.float64],
    map_xy_field_m: NDArray[np.float64],
    centre_field_m: tuple[float, float],
    search_radius_m: float,
    tol_m: float = 0.02,
    min_inliers: int = 3,
    min_fraction: float = 0.6,
    max_hypotheses: int = 20000,
) -> Relocalization:
    """Global search with unknown heading: two-point hypotheses, scored on every detection.

    Every pair of detections is paired with every pair of map plants (within *search_radius_m* of
    *centre_field_m*) that lies the same distance apart (± 2 *tol_m*); each pairing fixes a rigid transform,
    which is scored by the detections landing on map plants. Used when the robot may have turned arbitrarily
    while nothing was in view (detections alone, no odometry). Refuses to decide when a rival pose away from
    the best one is as well supported.

    Args:
        det_robot_m: ``(K, 2)`` detection ground points in the robot frame (unclipped boxes only).
        map_xy_field_m: ``(M, 2)`` map plant positions.
        centre_field_m: Where to search around, field metres.
        search_radius_m: Map plants farther than this from the centre are not considered.
        tol_m: Inlier distance. Raising it tolerates worse maps and admits more rivals.
        min_inliers: Fewest inliers to accept.
        min_fraction: Fewest inliers as a fraction of the detections.
        max_hypotheses: Cap on scored hypotheses (the closest-distance pairings are kept).
    """
    K = len(det_robot_m)
    prior = Pose2D(float(centre_field_m[0]), float(centre_field_m[1]), 0.0)
    if K < 3:
        return Relocalization(False, prior, reason="too few detections")
    near = map_xy_field_m[np.linalg.norm(map_xy_field_m - np.asarray(centre_field_m), axis=1) < search_radius_m]
    if len(near) < 3:
        return Relocalization(False, prior, reason="no map nearby")
    di, dj = np.triu_indices(K, 1)
    mi, mj = np.triu_indices(len(near), 1)
    d_det = np.linalg.norm(det_robot_m[di] - det_robot_m[dj], axis=1)
    d_map = np.linalg.norm(near[mi] - near[mj], axis=1)
    order = np.argsort(d_map)
    d_sorted = d_map[order]
    hyp_a, hyp_b = [], []
    for p in range(len(di)):
        lo = np.searchsorted(d_sorted, d_det[p] - 2 * tol_m)
        hi = np.searchsorted(d_sorted, d_det[p] + 2 * tol_m)
        q = order[lo:hi]
        if len(q):
            hyp_a.append(np.full(len(q), p))
            hyp_b.append(q)
    if not hyp_a:
        return Relocalization(False, prior, reason="weak")
    pa, qb = np.concatenate(hyp_a), np.concatenate(hyp_b)
    # both orientations of each map pair
    src0, src1 = det_robot_m[di[pa]], det_robot_m[dj[pa]]
    dst0 = np.concatenate([near[mi[qb]], near[mj[qb]]])
    dst1 = np.concatenate([near[mj[qb]], near[mi[qb]]])
    src0, src1 = np.concatenate([src0, src0]), np.concatenate([src1, src1])
    if len(src0) > max_hypotheses:
        err = np.abs(np.linalg.norm(src1 - src0, axis=1) - np.linalg.norm(dst1 - dst0, axis=1))
        keep = np.argsort(err)[:max_hypotheses]
        src0, src1, dst0, dst1 = src0[keep], src1[keep], dst0[keep], dst1[keep]
    ang = (np.arctan2(dst1[:, 1] - dst0[:, 1], dst1[:, 0] - dst0[:, 0])
           - np.arctan2(src1[:, 1] - src0[:, 1], src1[:, 0] - src0[:, 0]))
    c, s = np.cos(ang), np.sin(ang)
    mid_s, mid_d = 0.5 * (src0 + src1), 0.5 * (dst0 + dst1)
    tx = mid_d[:, 0] - (c * mid_s[:, 0] - s * mid_s[:, 1])
    ty = mid_d[:, 1] - (s * mid_s[:, 0] + c * mid_s[:, 1])
    # every detection under every hypothesis
    X = c[:, None] * det_robot_m[None, :, 0] - s[:, None] * det_robot_m[None, :, 1] + tx[:, None]
    Y = s[:, None] * det_robot_m[None, :, 0] + c[:, None] * det_robot_m[None, :, 1] + ty[:, None]
    tree = cKDTree(near)
    d, idx = tree.query(np.column_stack([X.ravel(), Y.ravel()]), distance_upper_bound=tol_m)
    d = d.reshape(len(ang), K)
    inl = np.isfinite(d)
    count = inl.sum(axis=1)
    score = count - np.where(inl, d, tol_m).sum(axis=1) / (tol_m * K) * 0.5
    best = int(np.argmax(score))
    n_best = int(count[best])
    # a rival is any clearly different pose: elsewhere, or the same place at another heading (a two-row
    # lattice maps onto itself turned by half a turn)
    dyaw = np.abs((ang - ang[best] + np.pi) % (2 * np.pi) - np.pi)
    far = (np.hypot(tx - tx[best], ty - ty[best]) > 3 * tol_m) | (dyaw > 0.1)
    runner = int(count[far].max()) if far.any() else 0
    if n_best < max(min_inliers, math.ceil(min_fraction * K)):
        return Relocalization(False, prior, n_best, runner, "weak")
    if runner >= n_best - 1:  # with any heading allowed, demand a clear margin
        return Relocalization(False, prior, n_best, runner, "ambiguous")
    matched = idx.reshape(len(ang), K)[best]
    ok = matched < len(near)
    refined = fit_rigid_2d(det_robot_m[ok], near[matched[ok]])
    return Relocalization(True, refined, n_best, runner, "")
