"""Serving the console: a uvicorn server in the foreground (``rowsight console``) or in a thread (a run
with the console attached, the browser tests)."""

from __future__ import annotations

import ipaddress
import secrets
import socket
import threading
import time
from typing import Any

from rowsight.core.errors import InputError, RowsightError

#: Default port of ``rowsight console``.
DEFAULT_PORT = 8080
#: Default address: loopback only.
DEFAULT_HOST = "127.0.0.1"


def generate_token() -> str:
    """A fresh random control token (URL-safe, 32 characters)."""
    return secrets.token_urlsafe(24)


def is_loopback(host: str) -> bool:
    """Whether *host* is a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def free_port(host: str = DEFAULT_HOST) -> int:
    """A TCP port free on *host* now (for tests and ``--console 0``)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def check_bindable(host: str, port: int) -> None:
    """Refuse (one-line InputError) an address this machine cannot listen on now."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        family, _, _, _, addr = infos[0]
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(addr)
    except OSError as exc:
        raise InputError(f"{host}:{port}", "a free address of this machine to serve the console on",
                         exc.strerror or str(exc)) from None


def _uvicorn() -> Any:
    try:
        import uvicorn
    except ImportError:
        raise RowsightError('the operator console needs FastAPI and uvicorn: pip install "rowsight[console]"') \
            from None
    return uvicorn


def _check_port(port: int) -> int:
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError(None, "a TCP port from 0 to 65535", repr(port))
    return port


class ConsoleServer:
    """A uvicorn server for an app, run in the foreground (:meth:`run`) or in a thread (:meth:`start`).

    Args:
        app: The ASGI app (:func:`rowsight.console.app.create_app`).
        host: Address to bind (loopback by default).
        port: TCP port (0: a free one, chosen now).
        log_level: uvicorn's log level (its access log never sees the token: it travels in a header).
    """

    def __init__(self, app: Any, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 log_level: str = "warning") -> None:
        uvicorn = _uvicorn()
        port = _check_port(port) or free_port(host)
        self.host, self.port = host, port
        self.config = uvicorn.Config(app, host=host, port=port, log_level=log_level, access_log=False,
                                     server_header=False, lifespan="on")
        self.server = uvicorn.Server(self.config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The console's address, e.g. ``http://127.0.0.1:8080/``."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def run(self) -> None:
        """Serve until interrupted (Ctrl-C).

        Raises:
            InputError: the address cannot be bound (in use, or not this machine's), in one line.
        """
        check_bindable(self.host, self.port)
        self.server.run()

    def start(self, timeout_s: float = 10.0) -> ConsoleServer:
        """Serve from a daemon thread; returns once the server listens."""
        self._thread = threading.Thread(target=self.server.run, name="rowsight-console", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise InputError(f"{self.host}:{self.port}", "a free address to serve the console on",
                                 "the server did not start (address in use?)")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        """Stop a server started with :meth:`start` and wait for its thread."""
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
            self._thread = None

    def __enter__(self) -> ConsoleServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "ConsoleServer", "check_bindable", "free_port", "generate_token",
           "is_loopback"]
