"""Every control needs the token; a refused request changes nothing in the ledger; reads need none."""

from __future__ import annotations

import pytest

from rowsight.console.view import check_bearer
from tests.console.builders import snapshot
from tests.console.conftest import TOKEN

CONTROLS = ("/api/control/stop", "/api/control/start", "/api/control/cart-moved")
HEADERS = [
    # (Authorization header or None, expected status)
    (None, 401),
    ("", 401),
    ("Bearer", 401),
    ("Bearer ", 401),
    (f"Basic {TOKEN}", 401),
    (TOKEN, 401),
    ("Bearer wrong-token", 403),
    (f"Bearer {TOKEN}x", 403),
    (f"Bearer {TOKEN[:-1]}", 403),
    ("Bearer " + "x" * 5000, 403),
    (f"Bearer {TOKEN}", 200),
    (f"bearer {TOKEN}", 200),
]


@pytest.mark.parametrize("path", CONTROLS)
@pytest.mark.parametrize(("header", "status"), HEADERS)
def test_controls_need_the_token_and_refusals_change_nothing(client, ledger_url: str, path: str,
                                                             header: str | None, status: int) -> None:
    before = snapshot(ledger_url)
    got = client.post(path, headers={} if header is None else {"Authorization": header}, json={"field": "north"})
    assert got.status_code == status, got.text
    if status == 200:
        assert snapshot(ledger_url) != before
        return
    assert snapshot(ledger_url) == before  # every row of every table as it was
    assert got.json()["detail"]
    assert (got.headers.get("www-authenticate") == "Bearer") is (status == 401)
    assert TOKEN not in got.text


@pytest.mark.parametrize("path", ["/", "/api/plants", "/api/runs", "/api/alarms", "/api/events", "/api/state",
                                  "/static/console.js"])
def test_reads_need_no_token_and_change_nothing(client, ledger_url: str, path: str) -> None:
    before = snapshot(ledger_url)
    assert client.get(path).status_code == 200
    assert snapshot(ledger_url) == before


@pytest.mark.parametrize("method", ["get", "put", "delete"])
def test_controls_answer_only_post(client, ledger_url: str, method: str) -> None:
    before = snapshot(ledger_url)
    got = getattr(client, method)("/api/control/stop", headers={"Authorization": f"Bearer {TOKEN}"})
    assert got.status_code == 405
    assert snapshot(ledger_url) == before


@pytest.mark.parametrize(("header", "status"), HEADERS)
def test_check_bearer_table(header: str | None, status: int) -> None:
    assert check_bearer(header, TOKEN).status == status
