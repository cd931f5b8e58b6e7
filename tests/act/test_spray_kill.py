"""Spray once, even when the process is killed with SIGKILL at 30 random points and restarted each time.

Frames are grouped into ledger commits (a valve command always commits first): the kills land anywhere in a
group, and the resumed run still records exactly what the uninterrupted run records. The in-process check of
interruptions at chosen frames inside groups is ``tests/act/test_session.py``."""

import pytest

from rowsight.sim.topdown import TopDownSimulator, write_sequence
from tests.act.kill_harness import kill_and_resume


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    seq = tmp_path_factory.mktemp("bf") / "seq"
    write_sequence(TopDownSimulator().run("back-and-forth", seed=2, frames=400), seq)
    return seq


@pytest.mark.slow
def test_thirty_kills_lose_nothing_and_spray_nothing_twice(sequence, tmp_path):
    rep = kill_and_resume(sequence, tmp_path, kills=30, seed=0)
    assert rep.kills == 30
    assert rep.double_sprayed == 0
    assert rep.lost_treatments == [] and rep.extra_treatments == []
    assert rep.check_ok, rep.problems
    # the resumed run is the uninterrupted run: same treatments, valve events and field positions
    assert rep.treatments_match
    assert rep.events_match
    assert rep.plants_match
    # the commits were grouped (far fewer commits than frames), and the kills spread over the run's commits,
    # not all before it started or after it ended
    assert rep.reference_commits < rep.frames / 3
    assert len(set(rep.kill_frames)) >= min(20, rep.reference_commits // 3)
