"""The fertilize app end to end on a small simulated strip: files, exactly once, resume after a kill, refusals."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rowsight.act.ledger import open_ledger
from rowsight.apps.fertilize import run_fertilize
from rowsight.apps.fertilize_config import FertilizeRunConfig, FertilizeSettings
from rowsight.apps.simulate import simulate_strips_scene
from rowsight.core.errors import InputError
from rowsight.eval.fertilize import evaluate_fertilize
from rowsight.io.fertilize_run import read_fertilize_run
from rowsight.io.strips_scene import read_strips_scene
from rowsight.sim.strips import StripsSceneConfig

pytestmark = pytest.mark.slow
SMALL = StripsSceneConfig(width_px=640, height_px=480, fx_px=550.0)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("strips") / "scene"
    simulate_strips_scene(out, seed=3, frames=4, config=SMALL)
    return out


@pytest.fixture(scope="module")
def nodepth_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("strips") / "nodepth"
    simulate_strips_scene(out, seed=4, frames=2, depth=False, config=SMALL)
    return out


def _treated(run: Path) -> list[int]:
    with open_ledger(f"sqlite:///{run / 'ledger.db'}", read_only=True) as lg:
        return [t.plant_id for t in lg.treatments() if t.kind == "fertilize" and t.status == "sprayed"]


def test_a_run_writes_its_files_and_scores(scene: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    res = run_fertilize(scene, run, video=False)
    for name in ("plants.csv", "plan.json", "treatments.csv", "run.json", "overlay.png", "report.html", "map.json"):
        assert (run / name).is_file(), name
    rec = read_fertilize_run(run)
    assert rec.observations and {o.cls for o in rec.observations} <= {
        "cabbage", "red_cabbage", "small_cabbage", "small_red_cabbage"}
    assert res.frames == 4 and res.plants_mapped > 0
    ev = evaluate_fertilize(read_strips_scene(scene), rec)
    assert ev.plant_views > 0 and ev.treated_twice == 0
    assert 0.0 <= ev.class_accuracy <= 1.0
    with open_ledger(f"sqlite:///{run / 'ledger.db'}", read_only=True) as lg:
        assert lg.check().ok
    ids = _treated(run)
    assert len(ids) == len(set(ids)) == res.fertilized


def test_rerun_of_a_finished_run_fertilizes_nothing_again(scene: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    first = run_fertilize(scene, run, video=False)
    before = _treated(run)
    again = run_fertilize(scene, run, video=False)
    assert again.resumed and again.dose_ml == first.dose_ml
    assert _treated(run) == before and len(before) == first.fertilized


def test_a_crash_between_stops_resumes_without_repeats(scene: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"

    def crash(k: int) -> None:
        if k == 1:
            raise RuntimeError("power cut")

    with pytest.raises(RuntimeError):
        run_fertilize(scene, run, video=False, after_stop=crash)
    before = set(_treated(run))
    res = run_fertilize(scene, run, video=False)
    after = _treated(run)
    assert res.resumed and len(after) == len(set(after)) and before <= set(after)
    frames = {o.frame for o in read_fertilize_run(run).observations}
    rows = [o.frame for o in read_fertilize_run(run).observations]
    assert frames == {0, 1, 2, 3}
    assert len(rows) == len({(o.frame, o.plant_id) for o in read_fertilize_run(run).observations})


def test_sigkill_mid_run_then_resume_treats_each_plant_at_most_once(scene: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    code = textwrap.dedent(f"""
        import os, signal
        from rowsight.apps.fertilize import run_fertilize
        def kill(k):
            if k == 1:
                os.kill(os.getpid(), signal.SIGKILL)
        run_fertilize({str(scene)!r}, {str(run)!r}, video=False, after_stop=kill)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    before = _treated(run)
    res = run_fertilize(scene, run, video=False)
    after = _treated(run)
    assert res.resumed and len(after) == len(set(after)) and set(before) <= set(after)
    with open_ledger(f"sqlite:///{run / 'ledger.db'}", read_only=True) as lg:
        assert lg.check().ok


def test_without_depth_plants_are_not_fertilized_unless_a_canopy_top_is_named(nodepth_scene: Path,
                                                                             tmp_path: Path) -> None:
    res = run_fertilize(nodepth_scene, tmp_path / "a", video=False)
    assert res.fertilized == 0 and res.excluded.get("canopy height unknown", 0) > 0
    named = FertilizeSettings(run=FertilizeRunConfig(canopy_top_without_depth_m=0.25))
    res2 = run_fertilize(nodepth_scene, tmp_path / "b", settings=named, video=False)
    assert "canopy height unknown" not in res2.excluded


def test_ndvi_from_a_map_the_scene_lacks_is_refused(scene: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(scene, bare)
    shutil.rmtree(bare / "ms_map")
    doc = (bare / "scene.json").read_text()
    (bare / "scene.json").write_text(doc.replace('"ms_map": "ms_map"', '"ms_map": null'))
    with pytest.raises(InputError, match="NDVI map"):
        run_fertilize(bare, tmp_path / "run", ndvi_source="map", video=False)


def test_cli_bad_source_is_one_line(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "rowsight", "fertilize", str(tmp_path / "nope"), "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, check=False,
                          env={**os.environ, "COLUMNS": "200"})
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
