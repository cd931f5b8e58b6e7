"""Headless Chromium for the console's end-to-end tests (Playwright's sync API, Debian's ``chromium``).

The tests skip when Playwright or the browser is missing, unless ``ROWSIGHT_REQUIRE_BROWSER`` is set (CI
sets it): then a missing browser fails them.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("ROWSIGHT_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def need_browser(chromium: str = CHROMIUM) -> None:
    """Skip (or fail, under ``ROWSIGHT_REQUIRE_BROWSER``) when Playwright or *chromium* is missing."""
    why = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        why = "playwright is not installed (pip install playwright)"
    if why is None and not (Path(chromium).is_file() or shutil.which(chromium)):
        why = f"no Chromium at {chromium} (apt-get install chromium)"
    if why is None:
        return
    if os.environ.get("ROWSIGHT_REQUIRE_BROWSER"):
        pytest.fail(f"ROWSIGHT_REQUIRE_BROWSER is set but {why}")
    pytest.skip(why)
