"""rowsight.sim: simulators with exact ground truth (they stand beside the stack: no algorithm imports them).

:mod:`rowsight.sim.topdown` — a nadir camera over crop rows (LettuceMOT-like), rowsight's default data
source and test bench.
"""

from rowsight.sim.topdown import SCENARIOS, SimRun, TopDownSimConfig, TopDownSimulator, write_sequence

__all__ = ["SCENARIOS", "SimRun", "TopDownSimConfig", "TopDownSimulator", "write_sequence"]
