"""The weeding cycle and the ledger: claim before grasp, exactly once, resume after SAFE_STOP and after kill -9.

Run as a script (``python tests/act/test_weeding_cycle.py DB RUN GRASP_LOG``) it is the child process the kill
test kills: one patch on a SQLite ledger, every grasp appended (and fsync'ed) to GRASP_LOG — the "world".
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if __name__ == "__main__":  # the child of the kill test
    sys.path.insert(0, str(ROOT))

from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, ValveEvent, open_ledger  # noqa: E402
from rowsight.act.weeding import (  # noqa: E402
    GRIPPER_TOOL,
    KIND,
    PATCH_DONE,
    GantryConfig,
    SimulatedGantry,
    State,
    WeedingCycle,
    WristObservation,
    plan_picks,
)
from rowsight.core.errors import InputError  # noqa: E402
from rowsight.core.plants import Plants  # noqa: E402
from tests.act.test_weeding_builders import FakeWrist, fake_capture, free_weeds_layout  # noqa: E402


def _url(path: Path) -> str:
    return f"sqlite:///{path.resolve()}"


def _cycle(led, run, plants, plan, drv, wrist=None, **kw):
    return WeedingCycle(led, run, "patch-1", plan, drv, wrist or FakeWrist(), fake_capture, GantryConfig(),
                        plants=plants, **kw)


def test_a_patch_is_picked_once_recorded_and_checked(tmp_path):
    plants = free_weeds_layout(0)
    plan = plan_picks(plants)
    pulled = []
    with open_ledger(_url(tmp_path / "l.db")) as led:
        drv = SimulatedGantry()
        res = _cycle(led, "r1", plants, plan, drv, on_grasp=lambda t, xyz: pulled.append(t.plant_id)).run()
        assert res.message == PATCH_DONE and not res.stopped and not res.resumed
        assert res.picked == 10 and res.skipped == res.failed == 0
        assert res.total_time_s == pytest.approx(plan.estimated_s, rel=1e-9)  # the estimate is the simulated time
        assert res.weeds_per_min == pytest.approx(600.0 / res.total_time_s)
        assert pulled == [t.plant_id for t in plan.targets] == [g.plant_id for g in res.grasps]
        assert res.path.shape[1] == 5 and res.path[-1, 1:4] == pytest.approx(GantryConfig().home_xyz_m)
        assert set(np.unique(res.path[:, 4])) == {0.0, 1.0}
        tr = led.treatments(run_id=1)
        assert sorted(t.plant_id for t in tr) == sorted(pulled) and {t.status for t in tr} == {"sprayed"}
        assert {t.kind for t in tr} == {KIND} and {t.nozzle for t in tr} == {GRIPPER_TOOL}
        ev = led.valve_events(1)
        assert [e.action for e in ev] == ["open", "close"] * 10
        assert len(led.plants("patch-1", 1)) == len(plants)
        assert led.check().ok, led.check().problems
        # the claim of each weed was committed in an earlier step than its gripper events
        claim_frame = {t.plant_id: t.frame for t in tr}
        assert all(claim_frame[e.plant_id] < e.frame for e in ev)
        # running it again picks nothing: every target is restored from the ledger
        again = _cycle(led, "r1", plants, plan, SimulatedGantry()).run()
        assert again.resumed and again.grasps == [] and again.picked == 10 and again.restored == set(pulled)
        assert led.check().ok


def test_a_weed_treated_by_another_run_is_not_grasped(tmp_path):
    plants = free_weeds_layout(1)
    plan = plan_picks(plants)
    def isolation(t):  # the ledger refuses plants within radius + 5 cm of another run's treated plant
        return min(np.hypot(t.xyz_m[0] - o.xyz_m[0], t.xyz_m[1] - o.xyz_m[1]) for o in plan.targets if o is not t)

    first = max(plan.targets, key=isolation)
    assert isolation(first) > 0.1
    with open_ledger(_url(tmp_path / "l.db")) as led:
        other = led.open_run("earlier", "patch-1")
        x, y, _ = first.xyz_m
        led.commit(FrameCommit(other.run_id, 1, 0.0, 0, 0, 0, plants=(PlantRecord(99, x, y, 0.01, 1, 1, 1, 0, 0),),
                               claims=(Treatment(99, KIND, 0.0, 1, 0.0, 0, 0, 0, 0, other.run_id),)))
        led.commit(FrameCommit(other.run_id, 2, 1.0, 0, 0, 0, status_updates=((99, KIND, "sprayed"),),
                               events=(ValveEvent(0.5, 2, 0, 99, "open"), ValveEvent(0.9, 2, 0, 99, "close"))))
        led.finish_run(other.run_id)
        drv = SimulatedGantry()
        res = _cycle(led, "r2", plants, plan, drv).run()
        out = {o.plant_id: o for o in res.outcomes}
        assert out[first.plant_id].state is State.SKIPPED and "claim rejected" in out[first.plant_id].reason
        assert first.plant_id not in [g.plant_id for g in res.grasps] and res.picked == 9
        assert all(g.xyz_m[:2] != first.xyz_m[:2] for g in drv.grips)
        assert led.check().ok, led.check().problems


def test_wrist_skips_are_recorded_and_not_retried(tmp_path):
    plants = free_weeds_layout(2)
    plan = plan_picks(plants)
    a, b = plan.targets[0].plant_id, plan.targets[1].plant_id
    wrist = FakeWrist({a: WristObservation("crop"), b: WristObservation("none")})
    with open_ledger(_url(tmp_path / "l.db")) as led:
        res = _cycle(led, "r", plants, plan, SimulatedGantry(), wrist).run()
        assert res.skipped == 2 and res.picked == 8
        assert {t.plant_id for t in led.treatments(run_id=1)} == {t.plant_id for t in plan.targets} - {a, b}
        wrist2 = FakeWrist()
        again = _cycle(led, "r", plants, plan, SimulatedGantry(), wrist2).run()
        assert wrist2.calls == [] and again.skipped == 2


def test_safe_stop_then_resume_finishes_the_patch_exactly_once(tmp_path):
    plants = free_weeds_layout(3)
    plan = plan_picks(plants)
    # commands: lift 0-1; target 0 = 2..12; target 1: approach 13-14, confirm 15, descend 16-17, grasp 18,
    # lift move 19, wait 20 ← fails with the jaws closed on the weed
    with open_ledger(_url(tmp_path / "l.db")) as led:
        res = _cycle(led, "r", plants, plan, SimulatedGantry(fail_at=(20,))).run()
        assert res.stopped and res.message.startswith("safe stop at weed") and "holds a plant" in res.message
        states = [o.state for o in res.outcomes]
        assert states[:2] == [State.DONE, State.SAFE_STOP] and set(states[2:]) == {State.PENDING}
        held = plan.targets[1].plant_id
        status = {t.plant_id: t.status for t in led.treatments(run_id=1)}
        assert status == {plan.targets[0].plant_id: "sprayed", held: "failed"}
        assert led.check().ok, led.check().problems  # the run stays open: the jaws are still closed
        drv = SimulatedGantry(start_xyz=res.path[-1, 1:4])
        fin = _cycle(led, "r", plants, plan, drv).run()
        assert fin.message == PATCH_DONE and fin.resumed
        assert drv.grips[0].close is False  # first the held weed is dropped in a bin
        assert held not in [g.plant_id for g in fin.grasps] and len(fin.grasps) == 8
        assert fin.picked == 9 and fin.failed == 1
        rep = led.check()
        assert rep.ok, rep.problems
        assert rep.counts["open_valves"] == 0


def test_a_lower_drop_height_is_executed_and_estimated(tmp_path):
    cfg = GantryConfig(drop_z_m=0.12)
    plants = free_weeds_layout(4)
    plan = plan_picks(plants, cfg)
    with open_ledger(_url(tmp_path / "l.db")) as led:
        drv = SimulatedGantry(gantry=cfg)
        res = WeedingCycle(led, "r", "patch-1", plan, drv, FakeWrist(), fake_capture, cfg, plants=plants).run()
        assert res.picked == 10 and res.total_time_s == pytest.approx(plan.estimated_s, rel=1e-9)
        assert [g.xyz_m[2] for g in drv.grips if not g.close] == pytest.approx([0.12] * 10)
        assert led.check().ok
    assert plan.estimated_s > plan_picks(plants).estimated_s


def test_an_exception_stops_the_gantry_and_propagates(tmp_path):
    class Broken(FakeWrist):
        def check(self, target, rgbd):
            raise RuntimeError("perception crashed")

    plants = free_weeds_layout(0)
    with open_ledger(_url(tmp_path / "l.db")) as led:
        drv = SimulatedGantry()
        with pytest.raises(RuntimeError, match="perception crashed"):
            _cycle(led, "r", plants, plan_picks(plants), drv, Broken()).run()
        assert drv.stopped and drv.grips == []


def test_a_run_without_a_weeding_checkpoint_is_refused(tmp_path):
    plants = free_weeds_layout(0)
    with open_ledger(_url(tmp_path / "l.db")) as led:
        run = led.open_run("r", "patch-1")
        led.commit(FrameCommit(run.run_id, 1, 0.0, 0, 0, 0, checkpoint={"version": 99}))
        with pytest.raises(InputError, match="weeding checkpoint of version 1"):
            _cycle(led, "r", plants, plan_picks(plants), SimulatedGantry()).run()
    with pytest.raises(InputError, match="'gantry' frame"):
        plan_picks(Plants.empty(frame="field"))


# ----------------------------------------------------------------------------------------- kill -9
def _child(db: str, run: str, grasp_log: str) -> None:
    plants = free_weeds_layout(5)
    plan = plan_picks(plants)

    def grasp(target, xyz):
        with open(grasp_log, "a") as f:
            f.write(f"{target.plant_id}\n")
            f.flush()
            os.fsync(f.fileno())
        time.sleep(0.004)

    with open_ledger(_url(Path(db))) as led:
        cyc = WeedingCycle(led, run, "patch-1", plan, SimulatedGantry(), FakeWrist(), fake_capture, GantryConfig(),
                           plants=plants, on_grasp=grasp, after_commit=lambda f: time.sleep(0.003))
        res = cyc.run()
    print(res.message, flush=True)


def _last_frame(db: Path) -> int:
    if not db.exists():
        return -1
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.05)
        try:
            row = con.execute("SELECT MAX(frame) FROM frames").fetchone()
        finally:
            con.close()
    except sqlite3.Error:
        return -1
    return -1 if row is None or row[0] is None else int(row[0])


def test_kill_9_at_random_points_never_picks_a_weed_twice(tmp_path):
    db, log = tmp_path / "kill.db", tmp_path / "grasps.txt"
    cmd = [sys.executable, __file__, str(db), "bf", str(log)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    rng = np.random.default_rng(0)
    kills = 0
    for target in sorted(rng.choice(np.arange(1, 21), size=7, replace=False).tolist()):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        deadline = time.monotonic() + 30.0
        while proc.poll() is None and _last_frame(db) < target and time.monotonic() < deadline:
            time.sleep(0.001)
        time.sleep(float(rng.uniform(0.0, 0.012)))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            kills += 1
        proc.wait()
        assert proc.returncode in (0, -signal.SIGKILL), proc.stderr.read().decode()[-2000:] if proc.stderr else ""
        if proc.stderr:
            proc.stderr.close()
    assert kills >= 4
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert PATCH_DONE in done.stdout
    grasped = [int(v) for v in log.read_text().split()] if log.exists() else []
    assert len(grasped) == len(set(grasped)), f"a weed was grasped twice: {grasped}"
    plan = plan_picks(free_weeds_layout(5))
    with open_ledger(_url(db)) as led:
        rep = led.check()
        assert rep.ok, rep.problems
        tr = {t.plant_id: t.status for t in led.treatments()}
        targets = {t.plant_id for t in plan.targets}
        assert set(tr) == targets  # every target settled: sprayed, or failed (claimed before a crash)
        assert set(grasped) <= set(tr)  # nothing grasped without a claim
        assert {p for p, s in tr.items() if s == "sprayed"} <= set(grasped)
        assert rep.counts["planned"] == 0 and led.runs()[0].name == "bf"


if __name__ == "__main__":
    _child(*sys.argv[1:4])
