"""The claim lifecycle of a tool that treats plants one at a time: one home for weeding and fertilizing.

A :class:`ClaimRun` is one ledger run of one treatment *kind* (``"weed"``, ``"fertilize"``) whose commits
are numbered steps (``frame`` = step: the ledger asks for increasing frames, and a tool cycle has no camera
frames). Every commit carries the caller's checkpoint (a versioned JSON object), so a process killed at
any point (SIGKILL included) resumes by run name from its last commit.

The lifecycle, for each plant:

1. :meth:`ClaimRun.claim` commits a ``"planned"`` claim (with the plant's record) and returns whether it
   was granted; only a granted plant is treated (a refused claim: some run already treated it);
2. the tool acts;
3. :meth:`ClaimRun.result` commits ``"sprayed"`` (the tool acted: a valve opened, jaws closed) or
   ``"failed"`` with the tool's events.

A crash between 1 and 3 leaves the claim ``"planned"``: the plant may or may not have been treated. On
resume :meth:`ClaimRun.settle_crashed` marks every such claim ``"failed"`` (one commit) and returns their
plant ids, and the caller reports them: a plant is treated **at most once**, never repeated.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from rowsight.act.ledger import CommitResult, FrameCommit, Ledger, PlantRecord, Treatment, ValveEvent
from rowsight.core.errors import InputError

#: ``(x_m, y_m, yaw_rad)`` of ``T_field_robot`` stored with a commit.
Pose = tuple[float, float, float]
ZERO_POSE: Pose = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class OpenedRun:
    """What :meth:`ClaimRun.open` found.

    Attributes:
        resumed: The run existed and has commits.
        checkpoint: Its last checkpoint (checked for the version), or ``None`` for a new run.
    """

    resumed: bool
    checkpoint: dict[str, Any] | None


class ClaimRun:
    """One ledger run of claims, results and checkpoints (module docs).

    Args:
        ledger: The open ledger.
        run_name: Run name (resumed when it exists in *field*).
        field: Field name (the ledger's exactly-once rule is per field).
        kind: Treatment kind.
        checkpoint: ``checkpoint() → dict`` the caller's state, stored with every commit; it must hold
            ``"version"``.
        version: The checkpoint version this caller reads; another one is refused on resume.
        clock: ``clock() → seconds``: the time of each commit (the driver's clock).
        tool: The ledger's nozzle index of the tool.
        after_commit: Called with each committed step number (tests, live views).
    """

    def __init__(self, ledger: Ledger, run_name: str, field: str, kind: str, *,
                 checkpoint: Callable[[], dict[str, Any]], version: int, clock: Callable[[], float],
                 tool: int = 0, after_commit: Callable[[int], None] | None = None) -> None:
        self.ledger, self.run_name, self.field, self.kind = ledger, run_name, field, kind
        self._checkpoint, self.version, self.clock, self.tool = checkpoint, version, clock, tool
        self.after_commit = after_commit
        self.run_id = -1
        self.step = 0

    # ------------------------------------------------------------------ run
    def open(self, meta: dict[str, Any]) -> OpenedRun:
        """Open or resume the run; a resumed run's checkpoint must be of :attr:`version`.

        Raises:
            InputError: The stored checkpoint is not this caller's (another version or not a mapping).
        """
        info = self.ledger.open_run(self.run_name, self.field, meta=meta)
        self.run_id, self.step = info.run_id, info.last_frame or 0
        if info.last_frame is None:
            return OpenedRun(False, None)
        ck = info.checkpoint
        if not isinstance(ck, dict) or ck.get("version") != self.version:
            raise InputError(f"run {self.run_name!r}", f"a {meta.get('app', self.kind)} checkpoint of version "
                             f"{self.version}", repr(ck.get("version") if isinstance(ck, dict) else ck))
        return OpenedRun(True, ck)

    def commit(self, pose: Pose = ZERO_POSE, **kw: Any) -> CommitResult:
        """Commit the next step with the current checkpoint (keyword arguments go to :class:`FrameCommit`)."""
        self.step += 1
        res = self.ledger.commit(FrameCommit(self.run_id, self.step, self.clock(), *pose,
                                             checkpoint=self._checkpoint(), **kw))
        if self.after_commit is not None:
            self.after_commit(self.step)
        return res

    def finish(self) -> None:
        """Mark the run finished (every claim settled, every valve closed)."""
        self.ledger.finish_run(self.run_id)

    # ------------------------------------------------------------------ claims
    def claim(self, record: PlantRecord, dose_ml: float = 0.0, pose: Pose = ZERO_POSE) -> bool:
        """Commit a ``"planned"`` claim of *record*'s plant (its record upserted too); True when granted.

        The record's frames and times are replaced by this step's.
        """
        t = self.clock()
        f = self.step + 1
        rec = PlantRecord(record.plant_id, record.x_field_m, record.y_field_m, record.radius_m, record.class_id,
                          f, f, t, t)
        claim = Treatment(record.plant_id, self.kind, t, f, dose_ml, self.tool, *pose, self.run_id)
        res = self.commit(pose, plants=(rec,), claims=(claim,))
        return record.plant_id in res.claimed

    def result(self, plant_id: int, claimed: bool, acted: bool, events: Iterable[tuple[float, str]] = (),
               pose: Pose = ZERO_POSE) -> CommitResult:
        """Commit a plant's result: status ``"sprayed"`` (*acted*) or ``"failed"`` when *claimed*, and the
        tool's events ``(t_s, "open"|"close")`` in order (the caller's checkpoint says the rest)."""
        f = self.step + 1
        evs = tuple(ValveEvent(t, f, self.tool, plant_id, action) for t, action in events)
        updates = ((plant_id, self.kind, "sprayed" if acted else "failed"),) if claimed else ()
        return self.commit(pose, status_updates=updates, events=evs)

    def statuses(self) -> dict[int, str]:
        """This run's treatments of :attr:`kind`: plant id → status."""
        return {t.plant_id: t.status for t in self.ledger.treatments(run_id=self.run_id) if t.kind == self.kind}

    def settle_crashed(self, plant_ids: Iterable[int] | None = None, pose: Pose = ZERO_POSE) -> tuple[int, ...]:
        """Mark claims left ``"planned"`` (a crash between claim and result) ``"failed"`` in one commit.

        Args:
            plant_ids: Only these plants (in this order); ``None``: every planned claim of the run.
            pose: The pose stored with the commit.

        Returns:
            The settled plant ids (no commit when there are none).
        """
        status = self.statuses()
        ids = list(plant_ids) if plant_ids is not None else sorted(status)
        crashed = tuple(pid for pid in ids if status.get(pid) == "planned")
        if crashed:
            self.commit(pose, status_updates=tuple((pid, self.kind, "failed") for pid in crashed))
        return crashed
