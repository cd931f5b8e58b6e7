"""The results-sink options every pipeline command shares: ``--out-bag PATH`` and ``--live [PORT]``.

``--live`` takes an optional port: ``--live`` alone serves on :data:`~rowsight.viz.live.DEFAULT_PORT` (8765),
``--live 9000`` on 9000, ``--live 0`` on any free port (printed). Typer has no options with an optional value,
so :func:`expand_port_flags` (called by :func:`rowsight.cli.main.main`) gives a bare ``--live`` its default
before parsing: a port is a number, so whatever follows ``--live`` that is not one is not its value.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from collections.abc import Callable

    from rowsight.apps.result_sinks import ResultSinks

#: The live view's flag, and its port when given alone (rowsight.viz.live.DEFAULT_PORT; kept here so that the
#: CLI does not import foxglove to parse its arguments).
LIVE_FLAG, LIVE_DEFAULT_PORT = "--live", 8765

OutBag = Annotated[Path | None, typer.Option(
    "--out-bag", help="Also write the results as a new ROS 2 bag: PATH.mcap (one MCAP file) or a folder path "
                      "without a suffix (sqlite3 storage): images, vision_msgs detections and tracks, Foxglove "
                      "image annotations, field map, nozzle and gantry markers, row estimates and steering commands. "
                      "Never overwrites.")]
Live = Annotated[int | None, typer.Option(
    LIVE_FLAG, metavar="[PORT]", min=0, max=65535,
    help=f"Serve a Foxglove live view on ws://127.0.0.1:PORT (default {LIVE_DEFAULT_PORT}; 0: any free port): "
         "images with overlays, detections, tracks, the field map, valve and gantry states. Needs "
         "pip install \"rowsight[live]\".")]


def expand_port_flags(args: list[str], defaults: dict[str, int] | None = None) -> list[str]:
    """*args* with each flag of *defaults* (default: ``--live``) given its default port where no number follows
    it (``--live 0`` and ``--live=9000`` are left as they are); nothing after ``--`` is touched."""
    defaults = {LIVE_FLAG: LIVE_DEFAULT_PORT} if defaults is None else defaults
    out: list[str] = []
    for k, arg in enumerate(args):
        out.append(arg)
        if arg == "--":
            return out + args[k + 1:]
        if arg in defaults and not (k + 1 < len(args) and args[k + 1].isdigit()):
            out.append(str(defaults[arg]))
    return out


def spray_sink(sinks: ResultSinks, nozzles: Path | None) -> Callable[[Any], None] | None:
    """``run_spray``'s ``on_frame`` for *sinks* (:func:`rowsight.apps.result_sinks.spray_sink`)."""
    from rowsight.apps.result_sinks import spray_sink as sink

    return sink(sinks, nozzles)


def open_sinks(out_bag: Path | None, live: int | None, echo: Callable[[str], None], source: Path | None = None,
               topics: Any = None) -> ResultSinks:
    """The run's sinks, opened before it starts (a bad bag path or a busy port fails here, in one line); says
    where the live view listens. Results of a ROS bag *source* keep its absolute times."""
    from rowsight.apps.result_sinks import ResultSinks, source_t0_ns

    t0_ns = source_t0_ns(source, topics) if source is not None and (out_bag is not None or live is not None) else 0
    sinks = ResultSinks(out_bag=out_bag, live_port=live, t0_ns=t0_ns)
    if sinks.live is not None:
        echo(f"live view: ws://127.0.0.1:{sinks.live.port} (Foxglove: Open connection → Foxglove WebSocket)")
    return sinks
