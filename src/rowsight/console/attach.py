"""The console attached to a run in-process (``rowsight spray … --console PORT``): the same pages and controls
over the run's ledger, plus its live camera with overlays, fed from the run's ``on_frame`` sink."""

from __future__ import annotations

import time
from typing import Any

from rowsight.console.camera import LatestFrame
from rowsight.console.server import DEFAULT_HOST, ConsoleServer, generate_token
from rowsight.viz.draw import draw_boom, draw_hud, draw_tracks


class AttachedConsole:
    """A console served from a thread of the running process, showing its camera.

    Args:
        ledger_url: The run's ledger.
        port: TCP port (0: a free one).
        host: Address to bind (loopback by default).
        token: The control token (generated when None; see :attr:`token`).
        field: The run's field (shown first).
        nozzles: The boom's nozzle indices (the overlay's valve strip).
        min_interval_s: At most one camera frame is encoded per this many seconds (wall clock).
    """

    def __init__(self, ledger_url: str, *, port: int, host: str = DEFAULT_HOST, token: str | None = None,
                 field: str | None = None, nozzles: tuple[int, ...] = (), min_interval_s: float = 0.2) -> None:
        from rowsight.console.app import create_app

        self.token = token or generate_token()
        self.camera = LatestFrame()
        self.nozzles = tuple(nozzles)
        self.min_interval_s = float(min_interval_s)
        self._last = -float("inf")
        self.server = ConsoleServer(create_app(ledger_url, self.token, field=field, camera=self.camera),
                                    host=host, port=port)

    @property
    def url(self) -> str:
        """The console's address."""
        return self.server.url

    def on_frame(self, frame: Any) -> None:
        """A spray run's sink (``rowsight.apps.spray.SprayFrame``): draw its tracks, treated plants and valve
        states on the image and make it the console's latest camera frame (frames without an image: nothing)."""
        if frame.image is None:
            return
        now = time.monotonic()
        if now - self._last < self.min_interval_s:
            return
        self._last = now
        img = draw_tracks(frame.image, frame.tracks, set(frame.treated))
        img = draw_boom(img, list(self.nozzles or sorted(frame.open_nozzles)), frame.open_nozzles, frame.faulted)
        self.camera.put_image(draw_hud(img, [f"frame {frame.frame}  t {frame.t_s:.2f} s"]))

    def __enter__(self) -> AttachedConsole:
        self.server.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.stop()


__all__ = ["AttachedConsole"]
