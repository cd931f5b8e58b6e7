"""``MetricPlantMap``: one id per plant across stops, from plants measured in metres (not image boxes).

The fertilizing robot stops, characterises the plants in view (centre and canopy radius in metres, each with
its uncertainty), moves on and sees many of them again. The map keeps every plant in the field frame and
gives each observation the id of the plant it is: Hungarian matching (:func:`rowsight.core.assignment.assign`)
of the observations to the map's plants on centre distance, gated per pair at ``gate_radius_fraction`` of
the smaller canopy radius (at least ``min_gate_m``). A matched plant's centre and radius become the
inverse-variance weighted means of its observations; an unmatched observation starts a new plant with the
next id of **this map's** counter. Ids are never reused.

The state round-trips through :meth:`state` / :meth:`from_state`, so a resumed run gives a plant the id it
had before the crash (the ledger's claims are per id).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.assignment import assign
from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import InputError

STATE_VERSION = 1


@dataclass(frozen=True)
class PlantMapConfig:
    """:class:`MetricPlantMap`'s arguments (the ``map:`` section of the fertilize configuration)."""

    gate_radius_fraction: float = bounded(0.5, gt=0.0, le=2.0)
    min_gate_m: float = bounded(0.03, gt=0.0, le=1.0, unit="m")
    min_sd_m: float = bounded(0.002, gt=0.0, le=0.1, unit="m")

    def __post_init__(self) -> None:
        check_fields(self, "map")


class MetricPlantMap:
    """Plants in the field frame, each with an id, merged from metric observations.

    Args:
        gate_radius_fraction: Largest centre distance that matches, as a fraction of the smaller of the two
            canopy radii (the plant's and the observation's). Raising it merges neighbours that touch;
            lowering it splits one plant into two when its centre estimate moves between stops.
        min_gate_m: Smallest gate, metres (for seedlings whose radius is a few centimetres).
        min_sd_m: Floor of an observation's position and radius 1-sigma, metres (weights stay finite).
    """

    def __init__(self, gate_radius_fraction: float = 0.5, min_gate_m: float = 0.03, min_sd_m: float = 0.002) -> None:
        if not 0 < gate_radius_fraction <= 2:
            raise InputError(None, "gate_radius_fraction in (0, 2]", repr(gate_radius_fraction))
        if not 0 < min_gate_m <= 1:
            raise InputError(None, "min_gate_m in (0, 1] m", repr(min_gate_m))
        self.gate_radius_fraction, self.min_gate_m, self.min_sd_m = gate_radius_fraction, min_gate_m, min_sd_m
        self._next_id = 1
        self.ids = np.zeros(0, dtype=np.int64)
        self.xy_field_m = np.zeros((0, 2))
        self.radius_m = np.zeros(0)
        self._w_xy = np.zeros(0)  # summed inverse variances of the centre
        self._w_r = np.zeros(0)
        self.observations = np.zeros(0, dtype=np.int64)
        self.class_votes: list[dict[int, float]] = []

    @classmethod
    def from_config(cls, config: PlantMapConfig | None = None) -> MetricPlantMap:
        c = config if config is not None else PlantMapConfig()
        return cls(c.gate_radius_fraction, c.min_gate_m, c.min_sd_m)

    def __len__(self) -> int:
        return len(self.ids)

    def update(self, xy_field_m: ArrayLike, radius_m: ArrayLike, centre_sd_m: ArrayLike, radius_sd_m: ArrayLike,
               class_ids: ArrayLike, weights: ArrayLike | None = None) -> NDArray[np.int64]:
        """Merge one stop's observations; returns each observation's plant id.

        Args:
            xy_field_m: ``(N, 2)`` centres in the field frame, metres.
            radius_m: ``(N,)`` canopy radii, metres.
            centre_sd_m: ``(N,)`` 1-sigma of each centre, metres.
            radius_sd_m: ``(N,)`` 1-sigma of each radius, metres.
            class_ids: ``(N,)`` classes (a plant's class is the weighted vote of its observations).
            weights: ``(N,)`` extra weight per observation in [0, 1] (e.g. 0 for a plant cut by the image
                border: it is matched and given an id, but does not move the plant's estimate). None: 1.
        """
        xy = np.asarray(xy_field_m, dtype=np.float64).reshape(-1, 2)
        n = len(xy)
        r = np.asarray(radius_m, dtype=np.float64).reshape(n)
        sd_c = np.maximum(np.asarray(centre_sd_m, dtype=np.float64).reshape(n), self.min_sd_m)
        sd_r = np.maximum(np.asarray(radius_sd_m, dtype=np.float64).reshape(n), self.min_sd_m)
        cls = np.asarray(class_ids, dtype=np.int64).reshape(n)
        w = np.ones(n) if weights is None else np.clip(np.asarray(weights, dtype=np.float64).reshape(n), 0.0, 1.0)
        if not (np.isfinite(xy).all() and np.isfinite(r).all()):
            raise InputError(None, "finite plant centres and radii", "NaN or inf")
        out = np.zeros(n, dtype=np.int64)
        matched = np.zeros(n, dtype=bool)
        if len(self.ids) and n:
            d = np.linalg.norm(xy[:, None, :] - self.xy_field_m[None, :, :], axis=2)
            gate = np.maximum(self.gate_radius_fraction * np.minimum(r[:, None], self.radius_m[None, :]),
                              self.min_gate_m)
            res = assign(np.where(d <= gate, d / gate, np.inf), 1.0)
            for i, j in res.matches:
                out[i] = self.ids[j]
                matched[i] = True
                self._merge(j, xy[i], r[i], sd_c[i], sd_r[i], int(cls[i]), w[i])
        for i in np.flatnonzero(~matched):
            out[i] = self._add(xy[i], r[i], sd_c[i], sd_r[i], int(cls[i]), w[i])
        return out

    def _add(self, xy: NDArray[np.float64], r: float, sd_c: float, sd_r: float, cls: int, w: float) -> int:
        pid = self._next_id
        self._next_id += 1
        wc, wr = max(w, 1e-6) / sd_c**2, max(w, 1e-6) / sd_r**2
        self.ids = np.append(self.ids, pid)
        self.xy_field_m = np.vstack([self.xy_field_m, xy[None]])
        self.radius_m = np.append(self.radius_m, r)
        self._w_xy = np.append(self._w_xy, wc)
        self._w_r = np.append(self._w_r, wr)
        self.observations = np.append(self.observations, 1)
        self.class_votes.append({cls: max(w, 1e-6)})
        return pid

    def _merge(self, j: int, xy: NDArray[np.float64], r: float, sd_c: float, sd_r: float, cls: int, w: float) -> None:
        self.observations[j] += 1
        if w <= 0:
            return
        wc, wr = w / sd_c**2, w / sd_r**2
        self.xy_field_m[j] = (self.xy_field_m[j] * self._w_xy[j] + xy * wc) / (self._w_xy[j] + wc)
        self.radius_m[j] = (self.radius_m[j] * self._w_r[j] + r * wr) / (self._w_r[j] + wr)
        self._w_xy[j] += wc
        self._w_r[j] += wr
        votes = self.class_votes[j]
        votes[cls] = votes.get(cls, 0.0) + w

    def class_of(self, plant_id: int) -> int:
        """The plant's class: the heaviest vote of its observations."""
        votes = self.class_votes[self._row(plant_id)]
        return max(votes, key=lambda k: votes[k])

    def centre_sd_m(self, plant_id: int) -> float:
        """1-sigma of the plant's merged centre, metres."""
        return float(1.0 / np.sqrt(self._w_xy[self._row(plant_id)]))

    def _row(self, plant_id: int) -> int:
        rows = np.flatnonzero(self.ids == plant_id)
        if not len(rows):
            raise KeyError(plant_id)
        return int(rows[0])

    def rows(self, plant_ids: Sequence[int]) -> list[int]:
        """The map's row of each plant id (index into ``ids``, ``xy_field_m``, ``radius_m``)."""
        return [self._row(int(i)) for i in plant_ids]

    def state(self) -> dict[str, Any]:
        """A JSON-able snapshot (ids, estimates, weights, votes, the id counter)."""
        return {"version": STATE_VERSION, "next_id": self._next_id, "ids": self.ids.tolist(),
                "xy_field_m": self.xy_field_m.tolist(), "radius_m": self.radius_m.tolist(),
                "w_xy": self._w_xy.tolist(), "w_r": self._w_r.tolist(), "observations": self.observations.tolist(),
                "class_votes": [{str(k): v for k, v in d.items()} for d in self.class_votes],
                "params": [self.gate_radius_fraction, self.min_gate_m, self.min_sd_m]}

    @classmethod
    def from_state(cls, state: dict[str, Any], source: object = None) -> MetricPlantMap:
        """The map :meth:`state` saved.

        Raises:
            InputError: Not a state of this version, or inconsistent lengths.
        """
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise InputError(source, f"a plant map state of version {STATE_VERSION}",
                             repr(state.get("version") if isinstance(state, dict) else type(state).__name__))
        try:
            m = cls(*[float(v) for v in state["params"]])
            m._next_id = int(state["next_id"])
            m.ids = np.asarray(state["ids"], dtype=np.int64).reshape(-1)
            n = len(m.ids)
            m.xy_field_m = np.asarray(state["xy_field_m"], dtype=np.float64).reshape(n, 2)
            m.radius_m = np.asarray(state["radius_m"], dtype=np.float64).reshape(n)
            m._w_xy = np.asarray(state["w_xy"], dtype=np.float64).reshape(n)
            m._w_r = np.asarray(state["w_r"], dtype=np.float64).reshape(n)
            m.observations = np.asarray(state["observations"], dtype=np.int64).reshape(n)
            m.class_votes = [{int(k): float(v) for k, v in d.items()} for d in state["class_votes"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, "a complete plant map state", f"{type(exc).__name__}: {exc}") from None
        if len(m.class_votes) != n or (n and m._next_id <= int(m.ids.max())):
            raise InputError(source, "a consistent plant map state", "lengths or the id counter disagree")
        return m
