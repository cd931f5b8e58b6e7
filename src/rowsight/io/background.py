"""An iterator run ahead in a worker thread: the one home of the feed's prefetching."""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import TypeVar

T = TypeVar("T")


def background(source: Iterator[T], depth: int, name: str) -> Iterator[T]:
    """*source*'s items, produced in a daemon thread up to *depth* ahead of the consumer.

    The source's exception (any, ``KeyboardInterrupt`` too) is raised in the consumer at the point it
    occurred; closing the returned generator stops the thread and closes *source* (releasing files).
    """
    items: queue.Queue[tuple[str, object]] = queue.Queue(maxsize=max(depth, 1))
    stop = threading.Event()

    def work() -> None:
        try:
            for item in source:
                while not stop.is_set():
                    try:
                        items.put(("item", item), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            items.put(("end", None))
        except BaseException as exc:  # handed to the consumer, which raises it
            items.put(("error", exc))
        finally:
            close = getattr(source, "close", None)
            if close is not None:
                close()  # releases the video file or folder listing (and an upstream stage's thread)

    def consume() -> Iterator[T]:
        worker = threading.Thread(target=work, name=name, daemon=True)
        worker.start()
        try:
            while True:
                kind, value = items.get()
                if kind == "end":
                    return
                if kind == "error":
                    assert isinstance(value, BaseException)
                    raise value
                yield value  # type: ignore[misc]
        finally:
            stop.set()
            while worker.is_alive():  # unblock a worker waiting for room, then let it finish
                try:
                    items.get_nowait()
                except queue.Empty:
                    worker.join(timeout=0.05)

    return consume()


__all__ = ["background"]
