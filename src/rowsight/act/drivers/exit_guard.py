"""Close hardware valve drivers when the process ends, whichever way it ends (where the hardware allows).

A hardware driver (GPIO relays, a serial relay board) calls :func:`guard` when it has opened its hardware and
:func:`release` when it closed it. While any driver is guarded:

* at interpreter exit (a normal end, ``sys.exit``, an uncaught exception, Ctrl-C) every guarded driver is
  closed (:func:`atexit.register`): its valves are switched off and the hardware released;
* ``SIGTERM`` (what ``kill``, systemd and container runtimes send) becomes ``SystemExit(143)`` in the main
  thread, so ``finally`` blocks (the spray app's valve shutdown) and then the exit hook run. A handler the
  application installed itself is left alone.

``SIGKILL`` and a power cut cannot be caught: wire the valves so that a relay without power closes them.
"""

from __future__ import annotations

import atexit
import logging
import signal
import threading
import weakref
from types import FrameType
from typing import Protocol

log = logging.getLogger(__name__)

#: Exit status of a process ended by SIGTERM (128 + 15), as shells report it.
SIGTERM_EXIT_STATUS = 128 + int(signal.SIGTERM)


class _Closable(Protocol):
    def close(self) -> None: ...


_LIVE: weakref.WeakSet[_Closable] = weakref.WeakSet()
_installed = False
_lock = threading.Lock()


def guard(driver: _Closable) -> None:
    """Close *driver* at process exit unless :func:`release` was called first."""
    global _installed
    with _lock:
        _LIVE.add(driver)
        if _installed:
            return
        _installed = True
    atexit.register(close_guarded)
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) in (
            signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _on_sigterm)


def release(driver: _Closable) -> None:
    """*driver* closed itself: nothing to do for it at exit."""
    with _lock:
        _LIVE.discard(driver)


def guarded() -> int:
    """How many drivers are guarded now (tests and diagnostics)."""
    return len(_LIVE)


def close_guarded() -> None:
    """Close every guarded driver now (best effort: a failure is logged, the others are still closed)."""
    with _lock:
        drivers = list(_LIVE)
    for d in drivers:
        try:
            d.close()
        except Exception as exc:  # shutting down: report and carry on with the next driver
            log.error("closing valve driver %r at exit failed: %s: %s", d, type(exc).__name__, exc)
        release(d)


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(SIGTERM_EXIT_STATUS)


__all__ = ["SIGTERM_EXIT_STATUS", "close_guarded", "guard", "guarded", "release"]
