"""Writing files so that a failure never leaves a half-written or stray file: the one home of atomic writes.

Every output rowsight writes (exports, MOTChallenge files, run summaries, valve event logs) goes through
:func:`write_text_atomic`: the text goes to a temporary file beside the target, is fsync'd, and is renamed over
the target; on any error (a full disk, no permission) the temporary file is removed, the target is left as it
was, and the error is one line naming the user's file, never the temporary one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from rowsight.core.errors import InputError, RowsightError


def write_text_atomic(path: str | Path, text: str, what: str = "the file") -> Path:
    """Write *text* to *path* atomically (temporary file beside it, fsync, rename).

    Args:
        path: The file to write (its folder is created).
        text: The whole content (UTF-8; newlines written as given).
        what: What the file is, for messages (``"the export"``, ``"the tracks"``).

    Returns:
        *path* as a :class:`Path`.

    Raises:
        InputError: *path* is a directory.
        RowsightError: The write failed: one line naming *path* and the reason; nothing was written.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(p, f"a file to write {what} to", "a directory")
    tmp: str | None = None
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise RowsightError(f"{p}: cannot write {what} ({reason}); nothing was written") from None
    finally:
        if tmp is not None:
            try:
                Path(tmp).unlink(missing_ok=True)
            except OSError:
                pass
    return p
