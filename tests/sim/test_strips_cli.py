"""``rowsight simulate strips``: writes the scene folder with a one-line summary; bad input is one line, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.cli.main import main
from rowsight.io.strips_scene import read_strips_scene

SMALL_YAML = "width_px: 160\nheight_px: 120\nfx_px: 137.5\n"


def test_simulate_strips_writes_the_folder(tmp_path: Path, capsys):
    (tmp_path / "c.yaml").write_text(SMALL_YAML)
    out = tmp_path / "scene"
    with pytest.raises(SystemExit) as code:
        main(["simulate", "strips", "--seed", "4", "--frames", "2", "--no-depth", "--config", str(tmp_path / "c.yaml"),
              "--out", str(out)])
    assert code.value.code in (0, None)
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "2 frames" in line and "cabbages" in line and str(out) in line
    scene = read_strips_scene(out)
    assert len(scene.frames) == 2 and scene.simulated and scene.gt_plants and scene.ms_map is not None
    assert scene.load(1).rgb.shape == (120, 160, 3) and scene.load(1).depth_m is None
    for d in ("rgb", "nir", "red", "gt/instances", "gt/classes", "ms_map"):
        assert any((out / d).iterdir()), d


@pytest.mark.parametrize("config, args, fragment", [
    ("leaves: 3\n", (), "unknown key 'leaves'"),
    ("radius_m: [0.3, 0.1]\n", (), "min <= max"),
    (None, ("--seed", "-1"), "--seed"),
    (None, ("--frames", "0"), "--frames"),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path: Path, capsys, config, args, fragment):
    extra: tuple[str, ...] = ()
    if config is not None:
        (tmp_path / "c.yaml").write_text(config)
        extra = ("--config", str(tmp_path / "c.yaml"))
    with pytest.raises(SystemExit) as code:
        main(["simulate", "strips", "--out", str(tmp_path / "s"), *extra, *args])
    err = capsys.readouterr().err
    assert code.value.code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "s").exists()
