"""PostgreSQL backend: refusing foreign databases untouched, the missing-extra error, connection errors."""

from __future__ import annotations

import socket
import sys

import pytest

from rowsight.act.ledger import PostgresLedger, open_ledger
from rowsight.core.errors import InputError, RowsightError
from tests.act.conftest import raw_sql


def tables(url: str) -> list[str]:
    rows = raw_sql(url, "SELECT table_name FROM information_schema.tables WHERE table_schema = 'public' "
                        "ORDER BY table_name")
    return [r[0] for r in rows]


@pytest.mark.parametrize(
    "setup, match",
    [
        (("CREATE TABLE customers (id int)", "CREATE TABLE orders (id int)"), "other tables: customers, orders"),
        (("CREATE TABLE meta (key text, value text)", "INSERT INTO meta VALUES ('app', 'beetcount')"),
         "meta.app = 'beetcount'"),
    ],
)
def test_refuses_a_foreign_database_and_creates_nothing(pg_url: str, setup: tuple[str, ...], match: str) -> None:
    raw_sql(pg_url, *setup)
    before = tables(pg_url)
    with pytest.raises(InputError, match=match) as info:
        open_ledger(pg_url)
    assert "\n" not in str(info.value) and str(info.value).startswith("postgresql://")
    assert tables(pg_url) == before


def test_refuses_a_newer_schema(pg_url: str) -> None:
    open_ledger(pg_url).close()
    raw_sql(pg_url, "UPDATE meta SET value = '9' WHERE key = 'schema_version'")
    with pytest.raises(InputError, match="schema version 9"):
        open_ledger(pg_url)


def test_postgres_scheme_alias(pg_url: str) -> None:
    with open_ledger("postgres://" + pg_url.split("://", 1)[1]) as led:
        assert isinstance(led, PostgresLedger) and led.check().ok


def test_missing_psycopg_names_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "psycopg", None)  # import psycopg now raises ImportError
    with pytest.raises(RowsightError, match=r'pip install "rowsight\[postgres\]"'):
        open_ledger("postgresql://rowsight@127.0.0.1:5432/db")


def test_unreachable_server_is_one_line_without_the_password() -> None:
    pytest.importorskip("psycopg")
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(InputError) as info:
        open_ledger(f"postgresql://ana:hunter2@127.0.0.1:{port}/fields")
    message = str(info.value)
    assert "hunter2" not in message and f"ana:***@127.0.0.1:{port}" in message
    assert "reachable PostgreSQL" in message and "\n" not in message
