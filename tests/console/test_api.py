"""The console's JSON reads, its controls' effect on the ledger, the camera and the CLI's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.act.ledger import open_ledger
from rowsight.console.camera import LatestFrame
from tests.console.builders import STATUSES, make_ledger
from tests.console.conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}


def test_plants_carry_id_kind_status_and_field_position(client) -> None:
    plants = client.get("/api/plants").json()
    assert {p["id"]: p["status"] for p in plants} == STATUSES
    first = plants[0]
    assert first["kind"] == "spray" and first["field"] == "north" and first["run"] == "morning"
    assert (first["x_field_m"], first["y_field_m"]) == pytest.approx((0.4, 0.75))
    assert [p["kind"] for p in plants if p["status"] == "untreated"] == [None, None]
    assert client.get("/api/plants", params={"field": "elsewhere"}).json() == []


def test_runs_alarms_and_state(client) -> None:
    assert client.get("/api/runs").json() == [
        {"run_id": 1, "field": "north", "name": "morning", "last_frame": 1, "stopped": False}]
    alarms = client.get("/api/alarms").json()
    assert [(a["name"], a["run_id"], a["detail"]) for a in alarms] == [("row_lost", 1, "row_lost in the test")]
    state = client.get("/api/state").json()
    assert state["field"] == "north" and state["fields"] == ["north"] and state["stopped"] is False
    assert state["notice"] is None and state["camera"] is False


@pytest.mark.parametrize(("path", "event", "stopped"), [
    ("/api/control/stop", "stop", True),
    ("/api/control/start", "start", False),
])
def test_an_accepted_control_is_a_ledger_event(client, ledger_url: str, path: str, event: str,
                                               stopped: bool) -> None:
    got = client.post(path, headers=AUTH, json={"field": "north", "detail": "operator Ana"})
    assert got.status_code == 200, got.text
    assert got.json()["event"]["name"] == event and got.json()["state"]["stopped"] is stopped
    with open_ledger(ledger_url, read_only=True) as led:
        controls = led.events(kind="control")
    assert [(e.name, e.field, e.run_id, e.detail) for e in controls] == [(event, "north", None, "operator Ana")]
    assert client.get("/api/state").json()["stopped"] is stopped
    assert client.get("/api/runs").json()[0]["stopped"] is stopped


def test_patch_done_shows_the_notice_until_the_cart_moved(tmp_path) -> None:
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from rowsight.console.app import create_app

    url = make_ledger(tmp_path, alarms=("patch_done",))
    with TestClient(create_app(url, TOKEN)) as c:
        notice = c.get("/api/state").json()["notice"]
        assert notice is not None and notice["name"] == "patch_done"
        assert c.post("/api/control/cart-moved", headers=AUTH).status_code == 200
        assert c.get("/api/state").json()["notice"] is None


@pytest.mark.parametrize(("body", "status", "detail"), [
    (b"not json", 400, "JSON object"),
    (b"[1, 2]", 400, "JSON object"),
    (b'{"speed": 3}', 400, "field, run_id and detail only"),
    (b'{"run_id": "one"}', 400, "run_id must be an integer"),
    (b'{"run_id": 99}', 400, "run of field 'north'"),
    (b'{"field": ""}', 200, ""),  # an empty field means the console's own
])
def test_bad_control_bodies_are_400_and_record_nothing(client, ledger_url: str, body: bytes, status: int,
                                                       detail: str) -> None:
    got = client.post("/api/control/stop", headers={**AUTH, "Content-Type": "application/json"}, content=body)
    assert got.status_code == status, got.text
    assert detail in got.json().get("detail", "")
    with open_ledger(ledger_url, read_only=True) as led:
        assert len(led.events(kind="control")) == (1 if status == 200 else 0)


def test_unknown_control_is_404(client) -> None:
    assert client.post("/api/control/explode", headers=AUTH).status_code == 404


def test_camera_is_404_until_attached_and_a_frame_arrives(ledger_url: str) -> None:
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from rowsight.console.app import create_app

    with TestClient(create_app(ledger_url, TOKEN)) as c:
        got = c.get("/api/camera.jpg")
        assert got.status_code == 404 and got.json()["detail"] == "no run attached"
    cam = LatestFrame()
    with TestClient(create_app(ledger_url, TOKEN, camera=cam)) as c:
        assert c.get("/api/camera.jpg").json()["detail"] == "no frame yet"
        cam.put_image(np.zeros((24, 32, 3), np.uint8))
        got = c.get("/api/camera.jpg")
        assert got.status_code == 200 and got.headers["content-type"] == "image/jpeg"
        assert got.content[:2] == b"\xff\xd8" and c.get("/api/state").json()["camera"] is True


def test_the_page_and_its_files_come_from_the_package_with_a_strict_policy(client) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert "default-src 'self'" in page.headers["content-security-policy"]
    for src in ("/static/console.js", "/static/console.css"):
        assert client.get(src).status_code == 200
    assert "http://" not in page.text and "https://" not in page.text  # no CDN
    assert "https://" not in client.get("/static/console.js").text


@pytest.mark.parametrize(("args", "message"), [
    (["--ledger", "mysql://u@h/db"], "scheme 'mysql'"),
    (["--ledger", "sqlite:///{tmp}/missing.db"], "an existing ledger file"),
    (["--ledger", "sqlite:///{tmp}/not-a-ledger.db"], "not an SQLite database"),
    (["--ledger", "{url}", "--token", " "], "a non-empty token"),
])
def test_console_cli_refuses_in_one_line(tmp_path, capsys, ledger_url: str, args: list[str], message: str) -> None:
    from rowsight.cli.main import main

    (tmp_path / "not-a-ledger.db").write_text("hello")
    argv = ["console", *(a.format(tmp=tmp_path.resolve(), url=ledger_url) for a in args)]
    with pytest.raises(SystemExit) as done:
        main(argv)
    err = capsys.readouterr().err
    assert done.value.code == 2 and message in err and err.count("\n") == 1, err


@pytest.mark.parametrize("module", ["fastapi", "uvicorn"])
def test_a_missing_console_extra_is_one_line_naming_it(monkeypatch, ledger_url: str, module: str) -> None:
    import sys

    from rowsight.console.app import create_app
    from rowsight.console.server import ConsoleServer
    from rowsight.core.errors import RowsightError

    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    with pytest.raises(RowsightError, match=r'pip install "rowsight\[console\]"') as info:
        ConsoleServer(object()) if module == "uvicorn" else create_app(ledger_url, TOKEN)
    assert "\n" not in str(info.value)
