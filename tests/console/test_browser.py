"""End to end in headless Chromium: the page shows the ledger's plants with their status; stop without the
token is refused (the UI says so, the ledger is unchanged); with the token it is recorded and shown."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from rowsight.act.ledger import open_ledger
from tests.console.browser import ARGS, CHROMIUM, need_browser
from tests.console.builders import STATUSES, make_ledger, snapshot
from tests.console.conftest import TOKEN


@pytest.fixture(scope="module")
def browser() -> Iterator:
    need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def served(tmp_path) -> Iterator[tuple[str, str]]:
    """(console URL, ledger URL): a real uvicorn server in a thread on a free port."""
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    from rowsight.console.app import create_app
    from rowsight.console.server import ConsoleServer

    url = make_ledger(tmp_path)
    with ConsoleServer(create_app(url, TOKEN), port=0) as server:
        yield server.url, url


@pytest.fixture
def page(browser) -> Iterator:
    context = browser.new_context(viewport={"width": 1400, "height": 800})
    pg = context.new_page()
    pg.set_default_timeout(10_000)
    outside: list[str] = []
    pg.on("request", lambda r: outside.append(r.url) if not r.url.startswith("http://127.0.0.1") else None)
    yield pg
    context.close()
    assert outside == []  # nothing fetched from anywhere but the console


@pytest.mark.parametrize(("required", "outcome"), [("", "skipped"), ("1", "failed")])
def test_a_missing_browser_skips_unless_required(monkeypatch, required: str, outcome: str) -> None:
    monkeypatch.setenv("ROWSIGHT_REQUIRE_BROWSER", required)
    exc = pytest.skip.Exception if outcome == "skipped" else pytest.fail.Exception
    with pytest.raises(exc, match="chromium"):
        need_browser("/nonexistent/chromium")


def stop_events(ledger_url: str) -> list[str]:
    with open_ledger(ledger_url, read_only=True) as led:
        return [e.name for e in led.events(kind="control")]


def test_the_page_shows_the_ledgers_plants_with_their_status(page, served) -> None:
    console, _ = served
    page.goto(console)
    page.wait_for_selector("body[data-loaded='true']")
    rows = page.locator("#plants tbody tr")
    assert rows.count() == len(STATUSES)
    shown = {int(r.get_attribute("data-id")): r.get_attribute("data-status") for r in rows.all()}
    assert shown == STATUSES
    assert page.locator("#plants tbody tr[data-id='1'] td.status").inner_text() == "sprayed"
    assert page.locator("#field-map circle").count() == len(STATUSES)
    assert page.locator("#field-map circle.failed").count() == 1
    assert page.locator("#alarms li[data-name='row_lost']").count() == 1
    assert page.locator("#camera-none").is_visible()


def test_stop_without_the_token_is_refused_and_with_it_recorded(page, served) -> None:
    from playwright.sync_api import expect

    console, ledger_url = served
    page.goto(console)
    page.wait_for_selector("body[data-loaded='true']")
    before = snapshot(ledger_url)
    page.click("#btn-stop")
    expect(page.locator("#message")).to_contain_text("401")
    assert page.get_attribute("#message", "data-outcome") == "refused"
    assert snapshot(ledger_url) == before
    page.fill("#token", "not-the-token")
    page.click("#btn-stop")
    expect(page.locator("#message")).to_contain_text("403")
    assert snapshot(ledger_url) == before and stop_events(ledger_url) == []

    page.fill("#token", TOKEN)
    page.click("#btn-stop")
    page.wait_for_selector("#message[data-outcome='accepted']")
    assert stop_events(ledger_url) == ["stop"]
    page.wait_for_selector("#status-badge[data-stopped='true']")
    assert "stopped" in page.inner_text("#status-badge")


def test_the_token_may_come_in_the_url_fragment(page, served) -> None:
    console, ledger_url = served
    page.goto(f"{console}#token={TOKEN}")
    page.wait_for_selector("body[data-loaded='true']")
    assert "#token" not in page.url  # taken out of the address bar
    page.click("#btn-start")
    page.wait_for_selector("#message[data-outcome='accepted']")
    assert stop_events(ledger_url) == ["start"]
