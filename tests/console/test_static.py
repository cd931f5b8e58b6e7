"""Static files come only from the console's folder, by exact name: traversal, encoded or not, is 404 —
through the TestClient and as raw bytes on a socket to a real uvicorn server (no client normalises the
path there)."""

from __future__ import annotations

import socket

import pytest

from tests.console.conftest import TOKEN

TRAVERSALS = [
    "/static/../app.py",
    "/static/..%2fapp.py",
    "/static/%2e%2e/app.py",
    "/static/%2e%2e%2fapp.py",
    "/static/%2E%2E%2Fapp.py",
    "/static/%252e%252e%252fapp.py",
    "/static/..%5capp.py",
    "/static/..\\app.py",
    "/static/%2e%2e%5c%2e%2e%5cpyproject.toml",
    "/static/....//app.py",
    "/static/%c0%ae%c0%ae/app.py",
    "/static/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    "/static//etc/passwd",
    "/static/%2fetc%2fpasswd",
    "/static/console.js%00.png",
    "/static/./console.js/..",
    "/static/view.py",
    "/static/__init__.py",
    "/static/",
    "/..%2f..%2fpyproject.toml",
    "/%2e%2e/%2e%2e/pyproject.toml",
    "/api/../app.py",
]
SECRETS = (b"create_app", b"[project]", b"root:", b"def ")


@pytest.mark.parametrize("path", TRAVERSALS)
def test_traversal_through_the_test_client_is_404(client, path: str) -> None:
    got = client.get(path)
    assert got.status_code == 404, (path, got.status_code)
    assert not any(s in got.content for s in SECRETS)


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    from rowsight.console.app import create_app
    from rowsight.console.server import ConsoleServer
    from tests.console.builders import make_ledger

    url = make_ledger(tmp_path_factory.mktemp("ledger"))
    with ConsoleServer(create_app(url, TOKEN), port=0) as server:
        yield server


def raw_get(host: str, port: int, path: str) -> tuple[int, bytes]:
    """Send ``GET <path>`` exactly as given (no normalisation) and return (status, whole answer)."""
    with socket.create_connection((host, port), timeout=5) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode("latin-1"))
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    status = int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/") else 0
    return status, data


@pytest.mark.parametrize("path", TRAVERSALS)
def test_raw_traversal_to_a_real_server_is_refused(live_server, path: str) -> None:
    status, data = raw_get(live_server.host, live_server.port, path)
    assert status in (400, 404), (path, data[:200])  # uvicorn itself may refuse a malformed request line
    assert not any(s in data for s in SECRETS)


def test_raw_requests_for_the_real_files_work(live_server) -> None:
    for path in ("/", "/static/console.js", "/static/console.css"):
        status, data = raw_get(live_server.host, live_server.port, path)
        assert status == 200 and b"Content-Security-Policy" in data.split(b"\r\n\r\n")[0].title()
