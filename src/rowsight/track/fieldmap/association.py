"""Registration and association, the field-map tracker's steps 2 and 3.

**Register**: when the pose is uncertain (start of a run, fast motion, missed frames, after a blind stretch)
the detections are aligned with the map by a search over translations (and, after long blind stretches,
headings) that refuses rival alignments instead of guessing. **Associate**: detections are assigned one to
one to the map's plants projected into the image (border-cut boxes compare only their inner edges) within
a gate that widens with the pose uncertainty and never reaches a neighbouring plant; the pose is fitted to
the matched plants, its heading blended with the predicted one by their uncertainties.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rowsight.core.assignment import assign
from rowsight.core.transforms import Pose2D
from rowsight.track.fieldmap.frame_view import FrameView
from rowsight.track.fieldmap.geometry import box_cost, translate_fit
from rowsight.track.fieldmap.relocalize import Relocalization, register_local, relocalize, relocalize_any_heading
from rowsight.track.fieldmap.state import SIGMA_FIT1, SIGMA_FIT3, SIGMA_SEARCH, Step, TrackerState
from rowsight.track.registration import fit_rigid_2d

#: Tentative plants seen within this many frames may anchor a search where no confirmed plant is near.
_RECENT_FRAMES = 2
#: Frames without any measurement after which a search also tries a few headings.
_BLIND_SEARCH_AFTER = 5


def _unambiguous(cost: NDArray[np.float64], rows: NDArray[np.int64], cols: NDArray[np.int64],
                 clearance: float) -> NDArray[np.bool_]:
    """``(len(rows),)`` whether each assigned pair has no rival within *clearance*: no other plant near its
    detection and no other detection near its plant (then even an uncertain pose cannot have swapped it)."""
    out = np.zeros(len(rows), dtype=bool)
    for k, (i, j) in enumerate(zip(rows.tolist(), cols.tolist(), strict=True)):
        row, col = np.delete(cost[i], j), np.delete(cost[:, j], i)
        out[k] = not ((row < clearance).any() or (col < clearance).any())
    return out


class AssociationSteps(TrackerState):
    """Steps 2 (register) and 3 (associate) of :class:`~rowsight.track.fieldmap.FieldMapTracker`."""

    def _register(self, v: FrameView, s: Step) -> None:
        """Search translations (and headings, when long blind) aligning the detections with the map."""
        a = self.config.association
        m = self.map
        if s.sigma <= a.coarse_sigma_m or m.n == 0 or v.full.sum() < 2:
            return
        rows = np.flatnonzero(m.alive[: m.n] & (m.n_pos[: m.n] >= 1))
        conf = rows[m.ids[rows] >= 0]
        recent = rows[(m.ids[rows] < 0) & (self.frame - m.last_frame[rows] <= _RECENT_FRAMES)]
        centre = np.array([s.T_pred.x_m, s.T_pred.y_m])
        reach = math.hypot(v.width_px, v.height_px) * v.mpp + 0.5
        conf_near = conf[np.linalg.norm(m.xy_field_m[conf] - centre, axis=1) < reach + 3 * s.sigma]
        # confirmed plants are the better anchors; recent candidates serve where none is near (a new area)
        refs = conf_near if len(conf_near) >= 2 else np.concatenate([conf_near, recent])
        if len(refs) == 0:
            return
        tol = max(a.relocalize_tol_m, 2.5 * self._residual_m)
        pts = v.g_robot[v.full]
        rel: Relocalization
        if s.sigma > a.global_search_sigma_m and len(conf_near):
            rel = relocalize_any_heading(pts, m.xy_field_m[conf], (s.T_pred.x_m, s.T_pred.y_m),
                                         search_radius_m=min(3.0 * s.sigma + 1.0, 8.0), tol_m=tol,
                                         min_fraction=a.min_inlier_fraction)
        elif s.sigma > a.relocalize_sigma_m and self._blind_frames > _BLIND_SEARCH_AFTER and len(conf_near):
            # after a blind stretch the heading may have changed too: a few yaw offsets around the prior
            rel = relocalize(pts, m.xy_field_m[conf_near], s.T_pred, search_radius_m=min(3.0 * s.sigma + 0.1, 5.0),
                             tol_m=tol, yaw_offsets_rad=(0.0, -0.03, 0.03, -0.07, 0.07),
                             min_fraction=a.min_inlier_fraction)
        else:
            radius = 3.0 * s.sigma + tol
            if self._t_fix is not None:  # no farther than the robot can have gone since the last fix
                radius = min(radius, self.config.motion.max_speed_mps * (v.t_s - self._t_fix) + tol)
            rel = register_local(pts, m.xy_field_m[refs], s.T_pred, s.sigma, search_radius_m=min(radius, 5.0),
                                 tol_m=tol, min_fraction=a.min_inlier_fraction)
        if rel.ok:
            s.T_pred, s.sigma, s.searched = rel.T_field_robot, SIGMA_SEARCH, True
            s.source += "+registered"
        elif rel.reason in ("ambiguous", "weak") and len(conf_near) and s.sigma > a.relocalize_sigma_m:
            s.lost = True  # plants in view near mapped ones, but which is which cannot be told: no new ids

    def _gate(self, sigma: float) -> float:
        a = self.config.association
        g = min(max(a.gate_m, 3.0 * self._residual_m) + 2.0 * sigma, a.max_gate_m)
        return min(g, a.gate_spacing_fraction * self._spacing_m) if math.isfinite(self._spacing_m) else g

    def _candidates(self, v: FrameView, T: Pose2D) -> NDArray[np.int64]:
        m = self.map
        rows = np.flatnonzero(m.alive[: m.n])
        if len(rows) == 0:
            return np.zeros(0, dtype=np.int64)
        fp_r = math.hypot(v.width_px, v.height_px) * v.mpp
        local = self._local_rows(rows, T, fp_r + 1.3)
        near = local[np.linalg.norm(m.xy_field_m[local] - [T.x_m, T.y_m], axis=1) < fp_r + 0.3]
        return near[np.isfinite(m.xy_field_m[near]).all(axis=1) & m.alive[near]]

    def _associate(self, v: FrameView, s: Step) -> None:
        """One-to-one assignment of detections to map plants, with a pose fit (two passes)."""
        m, a = self.map, self.config.association
        cand = s.cand if s.cand is not None else np.zeros(0, np.int64)
        det_to_row = np.full(v.n, -1, dtype=np.int64)
        T_corr, n_reg = s.T_pred, 0
        match_cost = np.zeros(0)
        gate = self._gate(s.sigma)
        if len(cand) and v.n:
            for _ in range(2):  # associate, correct the pose, associate again with the corrected pose
                pred = self._predicted_boxes(cand, v.camera.field_to_pixel(m.xy_field_m[cand], T_corr))
                sw = np.where(m.n_size[cand] >= 3, 0.25, 0.0)
                cost = box_cost(v.xyxy, v.edges, pred, sw) * v.mpp
                cost[~v.valid_g] = np.inf
                cost = cost + np.where(m.ids[cand] >= 0, 0.0, 0.25 * a.gate_m)[None, :]  # confirmed first
                asg = assign(cost, max_cost=gate)
                match_cost = cost[asg.rows, asg.cols]
                det_to_row[:] = -1
                det_to_row[asg.rows] = cand[asg.cols]
                mr = cand[asg.cols]
                ok = v.full[asg.rows] & (m.n_pos[mr] >= 1)
                # while the pose is uncertain only confirmed plants anchor it (candidates made in that state sit
                # wherever the uncertain pose put them) — unless a search has just registered it
                conf_ok = ok & (m.ids[mr] >= 0)
                if conf_ok.sum() >= 2:
                    ok = conf_ok
                elif not (s.searched or s.sigma <= a.relocalize_sigma_m):
                    ok = conf_ok | (ok & _unambiguous(cost, asg.rows, asg.cols, 2.0 * gate))
                src, dst = v.g_robot[asg.rows[ok]], m.xy_field_m[mr[ok]]
                n_reg = len(src)
                if n_reg == 0:
                    break
                w = np.minimum(m.n_pos[mr[ok]], a.position_window).astype(np.float64) + 1.0
                T_before = T_corr
                T_corr = self._fit_pose(s, src, dst, w)
                moved = math.hypot(T_corr.x_m - T_before.x_m, T_corr.y_m - T_before.y_m)
                if moved + abs(T_corr.yaw_rad - T_before.yaw_rad) * 0.6 < 0.5 * a.gate_m:
                    break  # the association cannot change: skip the second pass
                gate = self._gate(SIGMA_FIT3 if n_reg >= 3 else SIGMA_FIT1)
        s.det_to_row, s.T_corr, s.n_reg, s.match_cost = det_to_row, T_corr, n_reg, match_cost

    def _fit_pose(self, s: Step, src: NDArray[np.float64], dst: NDArray[np.float64],
                  w: NDArray[np.float64]) -> Pose2D:
        """The pose mapping *src* (robot m) onto *dst* (field m): a weighted rigid fit whose heading is blended
        with the predicted one by their uncertainties (a few close plants say little about the heading; noisy
        headings bend the map)."""
        if len(src) < 3:
            return translate_fit(s.T_pred, src, dst, w)
        fit = fit_rigid_2d(src, dst, w)
        spread = float(np.sqrt(np.mean(np.sum((src - src.mean(axis=0)) ** 2, axis=1))))
        sigma_pt = max(self._residual_m, 0.005)
        var_fit = (sigma_pt / max(spread, 1e-3)) ** 2 / len(src)
        var_pred = (self.motion.sigma_w_rad_s * (s.T_pred is not None and 1.0) / self.config.motion.frame_rate_hz
                    + 0.002) ** 2
        dyaw = math.remainder(fit.yaw_rad - s.T_pred.yaw_rad, math.tau)
        yaw = s.T_pred.yaw_rad + dyaw * var_pred / (var_pred + var_fit)
        return translate_fit(Pose2D(0.0, 0.0, yaw), src, dst, w)

    def _take_over_partials(self, v: FrameView, s: Step, is_matched: NDArray[np.bool_]) -> None:
        """Plants known only from partial views have uncertain centres: a full view nearby takes them over."""
        m = self.map
        assert s.cand is not None and s.det_to_row is not None and s.T_corr is not None
        cand, det_to_row = s.cand, s.det_to_row
        soft = np.flatnonzero((m.n_pos[cand] == 0) & ~is_matched[cand])
        free = np.flatnonzero((det_to_row < 0) & v.full)
        if not (len(soft) and len(free)):
            return
        cand_r = s.T_corr.inverse().apply(m.xy_field_m[cand[soft]])
        dist = np.linalg.norm(v.g_robot[free][:, None, :] - cand_r[None, :, :], axis=2)
        # at most half a plant away: a false positive beside the plant must not take it over
        soft_gate = min(self.config.association.max_gate_m, 0.5 * float(np.mean(self._median_size())) * v.mpp)
        asg = assign(dist, max_cost=soft_gate)
        det_to_row[free[asg.rows]] = cand[soft[asg.cols]]
        is_matched[cand[soft[asg.cols]]] = True
