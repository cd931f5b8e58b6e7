"""The commands' ``--out-bag``: what ``track``, ``detect`` and ``spray`` write into a bag is what they write into
their own files; a refused run leaves no bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rowsight.io.mot import read_mot
from tests.io.results_builders import T0_NS, boxes_of, read_bag


def test_track_cli_writes_the_tracks_it_writes_to_the_file(tmp_path: Path) -> None:
    from rowsight.cli.main import app
    from rowsight.sim.topdown import TopDownSimulator, write_sequence

    seq = tmp_path / "seq"
    write_sequence(TopDownSimulator(width_px=202, height_px=270, fx_px=320.0).run("straight", seed=1, frames=8), seq)
    out, bag_path = tmp_path / "t.txt", tmp_path / "out.mcap"
    res = CliRunner().invoke(app, ["track", str(seq), "--out", str(out), "--out-bag", str(bag_path)])
    assert res.exit_code == 0, res.output
    rec = read_mot(out)
    _, msgs = read_bag(bag_path)
    rows = []
    for frame, (_, msg) in enumerate(msgs["/rowsight/tracks"], start=1):
        rows += [(frame, int(d.id), *box) for d, box in zip(msg.detections, boxes_of(msg), strict=True)]
    want = sorted((int(f), int(i), *b) for f, i, b in zip(rec.frame, rec.ids, rec.xyxy, strict=True))
    assert len(msgs["/rowsight/tracks"]) == 8 and len(rows) == len(want) > 0
    np.testing.assert_allclose(np.array(sorted(rows)), np.array(want), atol=0.01)  # the file has 2 decimals
    assert len(msgs["/rowsight/image"]) == 8


def test_results_of_a_bag_keep_its_times(tmp_path: Path) -> None:
    """``rowsight detect BAG --out-bag`` stamps the results with the source images' own header times."""
    from rowsight.cli.main import app
    from tests.io.bag_builders import BagBuilder, noise_image

    stamps = [T0_NS + k * 40_000_000 for k in range(3)]
    src = BagBuilder()
    for k, t in enumerate(stamps):
        src.image("/cam/image", t + 5_000_000, noise_image(seed=k), "bgr8", stamp_ns=t)
    bag_in = src.write(tmp_path / "in_bag", "mcap")
    res = CliRunner().invoke(app, ["detect", str(bag_in), "--out", str(tmp_path / "d"), "--out-bag",
                                   str(tmp_path / "out.mcap")])
    assert res.exit_code == 0, res.output
    _, msgs = read_bag(tmp_path / "out.mcap")
    assert [t for t, _ in msgs["/rowsight/image"]] == stamps
    assert [t for t, _ in msgs["/rowsight/detections"]] == stamps


def test_spray_cli_bag_shows_the_valves_it_opened(tmp_path: Path) -> None:
    """``rowsight spray --out-bag``: the nozzles shown open are the valve events' nozzles and plants, and the
    field map ends with those plants treated."""
    import csv

    from rowsight.cli.main import app
    from rowsight.io.mot import MotRecords, write_mot
    from rowsight.sim.topdown import TopDownSimulator, write_sequence

    seq = write_sequence(TopDownSimulator().run("straight", seed=1, frames=60), tmp_path / "seq", write_images=False)
    gt = read_mot(seq / "gt" / "gt.txt")
    write_mot(seq / "det" / "det.txt", MotRecords(gt.frame, np.full(len(gt), -1), gt.xyxy, np.ones(len(gt))),
              kind="det")
    bag_path = tmp_path / "spray_bag"  # sqlite3 storage
    res = CliRunner().invoke(app, ["spray", str(seq), "--ledger", f"sqlite:///{tmp_path / 'l.db'}", "--out",
                                   str(tmp_path / "o"), "--no-images", "--odometry", str(seq / "odometry.csv"),
                                   "--out-bag", str(bag_path)])
    assert res.exit_code == 0, res.output
    with (tmp_path / "o" / "valve_events.csv").open() as f:
        opened = {(int(r["nozzle"]), int(r["plant_id"])) for r in csv.DictReader(f) if r["action"] == "open"}
    _, msgs = read_bag(bag_path)
    shown = {(m.id, int(m.text.split("#")[1])) for _, a in msgs["/rowsight/nozzles"] for m in a.markers
             if m.text.startswith("open")}
    assert shown == opened and len(opened) >= 2
    status: dict[int, str] = {}
    for _, a in msgs["/rowsight/field_map"]:
        status.update({m.id: m.text for m in a.markers})
    assert {pid for pid, s in status.items() if s == "treated"} == {pid for _, pid in opened}
    assert len(msgs["/rowsight/odometry"]) == 60 and "/rowsight/image" not in msgs


@pytest.mark.parametrize("extra", [[], ["--live", "0"]])
def test_a_refused_run_leaves_no_bag(tmp_path: Path, extra: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """A run refused before its first frame (here: no such source) is one line, exit 2, and leaves no bag, so the
    corrected command runs."""
    from rowsight.cli.main import main

    if extra:
        pytest.importorskip("foxglove", reason="foxglove-sdk (the live extra) is not installed")
    with pytest.raises(SystemExit) as ex:
        main(["track", str(tmp_path / "missing"), "--out", str(tmp_path / "t.txt"), "--out-bag",
              str(tmp_path / "o.mcap"), *extra])
    assert ex.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == []
