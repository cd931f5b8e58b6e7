"""One treatment session under every application (spray today; weed and fertilize next).

:class:`TreatmentSession` (ledger, run, field, kind) owns the claim → sprayed/failed/released lifecycle, the
actuator's acknowledgements and refusals, the commit grouping and the typed, versioned :class:`Checkpoint`;
it is driven by a :class:`TreatmentPlanner` and acts through an :class:`Actuator`, which
:func:`close_safely` closes on every exit path.
"""

from rowsight.act.session.protocols import (
    Actuator,
    ActuatorFault,
    CommandResult,
    PlanStepLike,
    ToolCommand,
    TreatmentPlanner,
)
from rowsight.act.session.session import (
    CommitGrouping,
    FrameOutcome,
    SessionCounts,
    Shutdown,
    ToolFor,
    TreatmentSession,
    close_safely,
)
from rowsight.act.session.state import CHECKPOINT_VERSION, Checkpoint, FaultRecord, SessionState

__all__ = [
    "CHECKPOINT_VERSION",
    "Actuator",
    "ActuatorFault",
    "Checkpoint",
    "CommandResult",
    "CommitGrouping",
    "FaultRecord",
    "FrameOutcome",
    "PlanStepLike",
    "SessionCounts",
    "SessionState",
    "Shutdown",
    "ToolCommand",
    "ToolFor",
    "TreatmentPlanner",
    "TreatmentSession",
    "close_safely",
]
