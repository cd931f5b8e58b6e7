"""The install keeps OpenCV headless; the MOT metrics need nothing beyond it; TrackEval, the reference, runs
without the GUI/plotting packages its wheel asks for.

The metrics come from ``motrics`` (a dependency: numpy only). TrackEval 1.3.0, which the parity tests
compare against, is no dependency: every release's wheel requires ``opencv-python`` (the GUI build: it
needs libGL and installs its own ``cv2`` over ``opencv-python-headless``), ``matplotlib`` and
``pycocotools``, none of which its HOTA, CLEAR and Identity metrics import; CI installs it aside with
``pip install --no-deps --target``. These tests fail if any install step lets the GUI build in.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

GUI_DISTRIBUTIONS = ("opencv-python", "opencv-contrib-python")
HEADLESS_DISTRIBUTIONS = ("opencv-python-headless", "opencv-contrib-python-headless")


def gui_section(build_info: str) -> dict[str, str]:
    """The ``GUI:`` block of ``cv2.getBuildInformation()`` as ``{entry: value}`` (``"GUI"`` included)."""
    lines = build_info.splitlines()
    for i, line in enumerate(lines):
        if line.strip().startswith("GUI:"):
            indent = len(line) - len(line.lstrip())
            out = {"GUI": line.split(":", 1)[1].strip()}
            for sub in lines[i + 1:]:
                if not sub.strip() or len(sub) - len(sub.lstrip()) <= indent:
                    break
                key, _, val = sub.strip().partition(":")
                out[key.strip()] = val.strip()
            return out
    return {}


_BACKEND = re.compile(r"(gtk|qt|win32|cocoa|wayland|framebuffer|opengl)", re.IGNORECASE)


def gui_backends(build_info: str) -> dict[str, str]:
    """``GUI`` and the windowing-backend entries (GTK, QT, Win32 UI, Cocoa, Wayland, …) of the block."""
    section = gui_section(build_info)
    return {k: v for k, v in section.items() if k == "GUI" or _BACKEND.match(k)}


def is_headless(build_info: str) -> bool:
    """``GUI: NONE`` (or ``NO``) and every windowing backend listed says ``NO``."""
    backends = gui_backends(build_info)
    return bool(backends) and all(v.upper().startswith("NO") for v in backends.values())


def test_gui_parser_flags_a_gui_build() -> None:
    """The parser itself: a GUI build's block (as printed by opencv-python 4.x on Linux) is caught."""
    gui = (
        "  Video I/O:\n"
        "  GUI:                           QT5\n"
        "    QT:                          YES (ver 5.15)\n"
        "      QT OpenGL support:         NO\n"
        "    GTK+:                        NO\n"
        "    VTK support:                 NO\n"
        "\n"
        "  Media I/O:\n"
    )
    assert gui_backends(gui) == {"GUI": "QT5", "QT": "YES (ver 5.15)", "QT OpenGL support": "NO",
                                 "GTK+": "NO"}
    assert not is_headless(gui)
    headless = "  GUI:                 NONE\n    VTK support:       NO\n    Built-in fonts:    sans\n"
    assert is_headless(headless)


@pytest.mark.parametrize("name", GUI_DISTRIBUTIONS)
def test_gui_opencv_is_not_installed(name: str) -> None:
    with pytest.raises(metadata.PackageNotFoundError):
        metadata.distribution(name)


def test_cv2_comes_from_the_headless_distribution() -> None:
    owners = metadata.packages_distributions().get("cv2", [])
    assert owners and set(owners) <= set(HEADLESS_DISTRIBUTIONS), owners
    import cv2

    dist = metadata.distribution(owners[0])
    files = {Path(str(dist.locate_file(f))).resolve() for f in dist.files or []}
    assert Path(cv2.__file__).resolve() in files


def test_cv2_has_no_gui_backend() -> None:
    import cv2

    info = cv2.getBuildInformation()
    assert gui_section(info), "no GUI: block in cv2.getBuildInformation()"
    assert is_headless(info), gui_section(info)


def test_rowsight_never_requires_gui_opencv() -> None:
    """No extra of rowsight (dev, postgres, …) may pull the GUI build back in, nor TrackEval (which does)."""
    reqs = metadata.requires("rowsight") or []
    names = {re.match(r"[A-Za-z0-9._-]+", r).group(0).lower().replace("_", "-") for r in reqs}  # type: ignore[union-attr]
    assert names.isdisjoint({*GUI_DISTRIBUTIONS, "trackeval"}), sorted(names)


def test_mot_metrics_are_a_plain_dependency() -> None:
    """``pip install .`` alone gives ``rowsight eval mot``: motrics is required, not an extra."""
    reqs = [r for r in metadata.requires("rowsight") or [] if r.lower().startswith("motrics")]
    assert reqs and all("extra ==" not in r for r in reqs), reqs


BLOCKED_RUN = r"""
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):
    def __init__(self, names):
        self.names = set(names)
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ImportError(f"blocked by test: {name}")
        return None

no_cv2 = Block({"cv2", "matplotlib", "pycocotools"})
sys.meta_path.insert(0, no_cv2)
import trackeval                                   # no cv2 at all, no matplotlib, no pycocotools
from trackeval.metrics import CLEAR, HOTA, Identity
no_cv2.names.discard("cv2")                        # rowsight itself uses (headless) cv2

import numpy as np
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import MotRecords
f = np.arange(1, 11)
boxes = np.column_stack([f * 10.0, f * 5.0, f * 10.0 + 40, f * 5.0 + 40])
gt = MotRecords(f, np.ones(10), boxes, np.ones(10))
m = evaluate_mot(gt, MotRecords(f, np.full(10, 7), boxes, np.ones(10)), backend="trackeval")
assert m.hota == 100 and m.idf1 == 100, m
assert not {"matplotlib", "pycocotools"} & {k.split(".")[0] for k in sys.modules}
print("TRACKEVAL-OK")
"""

DEFAULT_RUN = BLOCKED_RUN.replace("import trackeval ", "pass             ").replace(
    "from trackeval.metrics import CLEAR, HOTA, Identity", "").replace(
    'Block({"cv2", "matplotlib", "pycocotools"})', 'Block({"cv2", "matplotlib", "pycocotools", "trackeval"})'
).replace(', backend="trackeval")', ")").replace("TRACKEVAL-OK", "DEFAULT-OK")


def test_default_metrics_need_no_trackeval_gui_or_plotting_packages() -> None:
    """The default backend scores with TrackEval, matplotlib and pycocotools all unimportable."""
    run = subprocess.run([sys.executable, "-c", DEFAULT_RUN], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip().endswith("DEFAULT-OK"), run.stdout[-2000:]


@pytest.mark.trackeval
@pytest.mark.skipif(importlib.util.find_spec("trackeval") is None, reason="TrackEval not installed")
def test_trackeval_metrics_run_without_gui_and_plotting_packages() -> None:
    run = subprocess.run([sys.executable, "-c", BLOCKED_RUN], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip().endswith("TRACKEVAL-OK"), run.stdout[-2000:]
