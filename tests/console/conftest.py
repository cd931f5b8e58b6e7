"""Fixtures of the console tests: a built ledger, the app over it, a TestClient."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.console.builders import make_ledger

TOKEN = "test-token-1234"


@pytest.fixture
def ledger_url(tmp_path: Path) -> str:
    return make_ledger(tmp_path)


@pytest.fixture
def client(ledger_url: str) -> Iterator:
    pytest.importorskip("fastapi", reason='the console needs FastAPI (pip install "rowsight[console]")')
    from fastapi.testclient import TestClient

    from rowsight.console.app import create_app

    with TestClient(create_app(ledger_url, TOKEN)) as c:
        yield c
