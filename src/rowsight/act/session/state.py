"""The typed, versioned checkpoint of a treatment run and the session's own state inside it.

The checkpoint is what the ledger stores with the run's last committed frame (as JSON); a resumed run
restores the tracker, the planner and the session from it, so the rest of the run is what an uninterrupted
run would have done. A checkpoint of another :data:`CHECKPOINT_VERSION` is refused with one line.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rowsight.core.errors import InputError

#: Version of :class:`Checkpoint` (1: the spray app's untyped dict; 2: typed, commit grouping).
CHECKPOINT_VERSION = 2


@dataclass(frozen=True)
class FaultRecord:
    """The actuator's first fault, as the checkpoint keeps it.

    Attributes:
        t_s: When the failed command was sent, seconds.
        reason: The driver's one-line reason.
        plant_ids: Plants whose treatment was running or starting.
    """

    t_s: float
    reason: str
    plant_ids: tuple[int, ...] = ()


@dataclass
class SessionState:
    """What the session itself carries from frame to frame (and across a resume).

    Attributes:
        first_seen: Plant id → (frame, t_s) of its first report in this run.
        open: Tool index → plant id of the treatment whose open command was committed and not yet closed.
        fault: The actuator's first fault, if any.
        settled: Plants this run recorded as ``sprayed`` or ``failed`` (never retried).
        released: Plants whose claim this run gave back.
        acked: Opens the actuator acknowledged since the last commit (recorded ``sprayed`` with the next).
        refused: Opens the actuator refused since the last commit (recorded ``failed`` with the next).
        failed: Every plant an open was refused for (never counted as treated by a neighbour's pulse).
        prime_boxes: The last frame's detection boxes ``[x1, y1, x2, y2]`` (pixels), to prime a resumed tracker.
        last_commit_t_s: Time of the last committed frame, seconds (the commit-grouping clock).
        wanted_while_stopped: Plants the planner wanted to treat while the console had this run stopped.
    """

    first_seen: dict[int, tuple[int, float]] = field(default_factory=dict)
    open: dict[int, int] = field(default_factory=dict)
    fault: FaultRecord | None = None
    settled: list[int] = field(default_factory=list)
    released: list[int] = field(default_factory=list)
    acked: list[int] = field(default_factory=list)
    refused: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    prime_boxes: list[list[float]] = field(default_factory=list)
    last_commit_t_s: float | None = None
    wanted_while_stopped: list[int] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (integer keys become strings)."""
        return {
            "first_seen": {str(k): [int(v[0]), float(v[1])] for k, v in self.first_seen.items()},
            "open": {str(k): int(v) for k, v in self.open.items()},
            "fault": None if self.fault is None else {"t_s": self.fault.t_s, "reason": self.fault.reason,
                                                      "plants": list(self.fault.plant_ids)},
            "settled": list(self.settled), "released": list(self.released), "acked": list(self.acked),
            "refused": list(self.refused), "failed": list(self.failed), "prime_boxes": self.prime_boxes,
            "last_commit_t_s": self.last_commit_t_s, "wanted_while_stopped": list(self.wanted_while_stopped),
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SessionState:
        """Inverse of :meth:`to_dict`."""
        f = d.get("fault")
        return SessionState(
            first_seen={int(k): (int(v[0]), float(v[1])) for k, v in d["first_seen"].items()},
            open={int(k): int(v) for k, v in d["open"].items()},
            fault=None if f is None else FaultRecord(float(f["t_s"]), str(f["reason"]),
                                                     tuple(int(p) for p in f["plants"])),
            settled=[int(p) for p in d["settled"]], released=[int(p) for p in d["released"]],
            acked=[int(p) for p in d["acked"]], refused=[int(p) for p in d["refused"]],
            failed=[int(p) for p in d["failed"]],
            prime_boxes=[[float(x) for x in b] for b in d["prime_boxes"]],
            last_commit_t_s=None if d.get("last_commit_t_s") is None else float(d["last_commit_t_s"]),
            wanted_while_stopped=[int(p) for p in d.get("wanted_while_stopped", [])],
        )


@dataclass(frozen=True)
class Checkpoint:
    """Everything a run needs to carry on after its last committed frame.

    Attributes:
        tracker: The tracker's ``state_dict``.
        planner: The planner's ``state_dict``.
        session: The session's own state.
        version: :data:`CHECKPOINT_VERSION`.
    """

    tracker: dict[str, Any]
    planner: dict[str, Any]
    session: SessionState
    version: int = CHECKPOINT_VERSION

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form stored in the ledger."""
        return {"version": self.version, "tracker": self.tracker, "planner": self.planner,
                "session": self.session.to_dict()}

    @staticmethod
    def from_dict(d: Mapping[str, Any] | None, source: str, run: str) -> Checkpoint:
        """Read a stored checkpoint.

        Args:
            d: The stored mapping (``None`` when the last commit carried none).
            source: The ledger (for the message).
            run: The run name (for the message).

        Raises:
            InputError: No checkpoint, another version, or a damaged one (one line).
        """
        if d is None:
            raise InputError(source, f"a resumable checkpoint for run '{run}'",
                             "none (the run cannot continue in the same field frame)")
        version = d.get("version") if isinstance(d, Mapping) else None
        if version != CHECKPOINT_VERSION:
            raise InputError(source, f"a checkpoint of version {CHECKPOINT_VERSION} for run '{run}' (written by "
                             "this rowsight; start a new run with --run NAME)", f"version {version!r}")
        try:
            return Checkpoint(dict(d["tracker"]), dict(d["planner"]), SessionState.from_dict(d["session"]))
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise InputError(source, f"an intact checkpoint for run '{run}'",
                             f"a damaged one ({type(exc).__name__}: {exc})") from None


__all__ = ["CHECKPOINT_VERSION", "Checkpoint", "FaultRecord", "SessionState"]
