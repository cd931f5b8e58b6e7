"""``rowsight simulate weeding``: a one-line summary, the same bytes as the library, bad input in one line (exit 2)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rowsight.cli.main import main
from rowsight.sim.weeding import simulate_weeding


def rowsight(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)


def test_simulate_weeding_writes_the_scene_the_library_writes(tmp_path):
    out = rowsight("simulate", "weeding", "--seed", "2", "--out", tmp_path / "cli")
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    assert len(line.splitlines()) == 1 and "crops" in line and "weeds" in line and "fragmenting" in line
    assert "lx" in line and str(tmp_path / "cli") in line
    simulate_weeding(2, out=tmp_path / "lib")  # another process: the bytes must not depend on it
    for f in sorted(p.relative_to(tmp_path / "lib") for p in (tmp_path / "lib").rglob("*") if p.is_file()):
        assert (tmp_path / "cli" / f).read_bytes() == (tmp_path / "lib" / f).read_bytes(), f


@pytest.mark.parametrize(
    "config, args, fragment",
    [
        ("weeds_total: 3\n", (), "unknown key 'weeds_total'"),
        ("weeds: [30, 2]\n", (), "min <= max"),
        ("cell_m: 0.1\n", (), "cell_m"),
        ("[1, 2]\n", (), "mapping"),
        (None, ("--seed", "-1"), "--seed"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(tmp_path: Path, capsys, config, args, fragment):
    extra: tuple[str, ...] = ()
    if config is not None:
        (tmp_path / "c.yaml").write_text(config)
        extra = ("--config", str(tmp_path / "c.yaml"))
    with pytest.raises(SystemExit) as code:
        main(["simulate", "weeding", "--out", str(tmp_path / "s"), *extra, *args])
    err = capsys.readouterr().err
    assert code.value.code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "s").exists()
