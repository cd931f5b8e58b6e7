"""Rich progress bars for long CLI commands."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

err_console = Console(stderr=True)


@contextmanager
def progress_bar(description: str, total: int | None = None) -> Iterator[Callable[[int, int | None], None]]:
    """Yield a ``progress(done, total)`` callback that drives a rich bar on stderr."""
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True, disable=not err_console.is_terminal) as bar:
        task = bar.add_task(description, total=total)

        last = [0.0]

        def update(done: int, total_now: int | None) -> None:
            now = time.monotonic()
            if now - last[0] < 0.1 and (total_now is None or done < total_now):
                return  # at most ten redraws a second: the frame loops call this thousands of times
            last[0] = now
            bar.update(task, completed=done, total=total_now if total_now is not None else total)

        yield update
