"""The console attached to a spray run in-process: its camera shows the run's frames, and a stop sent over
HTTP with the token is obeyed by the run (no valve opens after it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.act.ledger import open_ledger
from tests.apps.conftest import sim_seq  # noqa: F401  (fixture)
from tests.console.conftest import TOKEN


def test_a_stop_from_the_attached_console_stops_the_run(sim_seq: Path, tmp_path: Path) -> None:  # noqa: F811
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    import httpx

    from rowsight.apps.spray import run_spray
    from rowsight.cli.console import chain_sinks
    from rowsight.console.attach import AttachedConsole

    url = f"sqlite:///{tmp_path / 'l.db'}"
    seen: dict[str, object] = {}

    def operator(sf) -> None:  # what a person at the console does, over HTTP
        if sf.frame == 10:
            got = httpx.get(f"{con.url}api/camera.jpg", timeout=5)
            seen["camera"] = (got.status_code, got.headers.get("content-type"), got.content[:2])
            refused = httpx.post(f"{con.url}api/control/stop", timeout=5)
            seen["refused"] = refused.status_code
            seen["stop"] = httpx.post(f"{con.url}api/control/stop", headers={"Authorization": f"Bearer {TOKEN}"},
                                      json={"field": "default"}, timeout=5).status_code

    with AttachedConsole(url, port=0, token=TOKEN, field="default", min_interval_s=0.0) as con:
        res = run_spray(sim_seq, url, tmp_path / "out", run_name="r", odometry=sim_seq / "odometry.csv",
                        on_frame=chain_sinks(con.on_frame, operator))
        assert httpx.get(f"{con.url}api/state", timeout=5).json()["stopped"] is True
    assert seen == {"camera": (200, "image/jpeg", b"\xff\xd8"), "refused": 401, "stop": 200}
    with open_ledger(url, read_only=True) as led:
        run = led.runs()[-1].run_id
        assert [e.frame for e in led.valve_events(run) if e.action == "open"] == []  # opens were due at 25+
        assert led.check().ok
    assert res.claimed == 0 and res.untreated_while_stopped


def test_spray_console_flag_serves_the_console_and_prints_the_token(sim_seq: Path, tmp_path: Path,  # noqa: F811
                                                                     capsys, monkeypatch) -> None:
    pytest.importorskip("uvicorn", reason='the console needs uvicorn (pip install "rowsight[console]")')
    from rowsight.cli.main import main

    monkeypatch.delenv("ROWSIGHT_CONSOLE_TOKEN", raising=False)
    url = f"sqlite:///{tmp_path / 'l.db'}"
    with pytest.raises(SystemExit) as done:
        main(["spray", str(sim_seq), "--ledger", url, "--out", str(tmp_path / "out"), "--odometry",
              str(sim_seq / "odometry.csv"), "--no-images", "--console", "0"])
    out = capsys.readouterr().out
    assert done.value.code in (0, None), out
    assert "console: http://127.0.0.1:" in out and "control token: " in out and "#token=" in out
