"""``rowsight console`` as a process: it prints where it listens and the generated token, serves the page,
and takes a control only with that token; a busy port is one line, exit 2."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import pytest

from rowsight.console.server import free_port


def _start(args: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ROWSIGHT_CONSOLE_TOKEN", None)
    return subprocess.Popen([sys.executable, "-m", "rowsight", "console", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def test_the_console_command_serves_and_prints_its_token(ledger_url: str) -> None:
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    import httpx

    port = free_port()
    proc = _start(["--ledger", ledger_url, "--port", str(port)])
    try:
        assert proc.stdout is not None
        head = proc.stdout.readline() + proc.stdout.readline()
        assert f"http://127.0.0.1:{port}/" in head, head
        token = re.search(r"control token: (\S+)", head).group(1)  # type: ignore[union-attr]
        base = f"http://127.0.0.1:{port}"
        for _ in range(200):  # until it listens
            try:
                page = httpx.get(base + "/", timeout=1)
                break
            except httpx.TransportError:
                time.sleep(0.05)
        assert page.status_code == 200
        assert httpx.post(base + "/api/control/stop", timeout=5).status_code == 401
        ok = httpx.post(base + "/api/control/stop", headers={"Authorization": f"Bearer {token}"}, timeout=5)
        assert ok.status_code == 200 and httpx.get(base + "/api/state", timeout=5).json()["stopped"] is True
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert token not in (proc.stderr.read() if proc.stderr else "")  # never logged


def test_a_busy_port_is_one_line(ledger_url: str) -> None:
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        proc = _start(["--ledger", ledger_url, "--port", str(busy.getsockname()[1]), "--token", "t"])
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and err.count("\n") == 1 and "a free address" in err, err
