"""``rowsight --version``, and ``rowsight eval mot``'s backends and one-line errors on hostile tracker files."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import rowsight
from tests.eval.test_mot_parity import TRACKEVAL_MARKS


def run(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_version_prints_the_installed_version_and_exits_0() -> None:
    out = run("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout == f"rowsight {metadata.version('rowsight')}\n"
    assert rowsight.__version__ == metadata.version("rowsight")


def test_version_goes_before_any_command() -> None:
    out = run("--version", "track")  # eager: no "missing argument" for the command
    assert out.returncode == 0 and out.stdout.startswith("rowsight ")


def sequence(root: Path) -> tuple[Path, list[str]]:
    seq = root / "seq"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=seq\nseqLength=10\nimWidth=640\nimHeight=480\n")
    rows = [f"{f},{pid},{100 * pid},{10 * f},40,40,1,1,1" for pid in (1, 2) for f in range(1, 11)]
    (seq / "gt" / "gt.txt").write_text("\n".join(rows) + "\n")
    return seq, [r.rsplit(",", 3)[0] + ",-1,-1,-1" for r in rows]


def test_eval_mot_refuses_a_detection_file_in_one_line(tmp_path) -> None:
    seq, rows = sequence(tmp_path)
    det = tmp_path / "det.txt"
    det.write_text("\n".join(",".join([r.split(",")[0], "-1", *r.split(",")[2:]]) for r in rows) + "\n")
    out = run("eval", "mot", "--gt", seq, "--tracks", det)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and str(det) in out.stderr and "a detection file?" in out.stderr


def test_eval_mot_unknown_backend_is_one_line(tmp_path) -> None:
    seq, rows = sequence(tmp_path)
    (tmp_path / "t.txt").write_text("\n".join(rows) + "\n")
    out = run("eval", "mot", "--gt", seq, "--tracks", tmp_path / "t.txt", "--backend", "pymotmetrics")
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "one of motrics, trackeval" in out.stderr


@pytest.mark.parametrize("backend", ["motrics", pytest.param("trackeval", marks=TRACKEVAL_MARKS)])
def test_eval_mot_backends_print_the_same_table(tmp_path, backend) -> None:
    seq, rows = sequence(tmp_path)
    rows[12] = rows[12].replace(",2,", ",7,", 1)  # plant 2 changes id at frame 3
    (tmp_path / "t.txt").write_text("\n".join(rows) + "\n")
    out = run("eval", "mot", "--gt", seq, "--tracks", tmp_path / "t.txt", "--backend", backend)
    assert out.returncode == 0, out.stderr
    header, row = out.stdout.splitlines()[:2]
    cells = dict(zip(header.split(), row.split(), strict=True))
    assert (cells["IDSW"], cells["twice+"]) == ("2", "1")
