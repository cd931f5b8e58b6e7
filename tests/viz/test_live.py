"""The Foxglove live view (``--live [PORT]``): its server, channels and schemas, as a WebSocket client sees them."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rowsight.cli.sink_options import LIVE_DEFAULT_PORT, expand_port_flags
from rowsight.core.errors import InputError, RowsightError
from rowsight.io.bags.types import typestore
from rowsight.viz.live import DEFAULT_HOST, DEFAULT_PORT, TF_TOPIC, LiveView
from tests.io.results_builders import frame_results
from tests.viz.foxglove_client import SUBPROTOCOLS, FoxgloveClient, channels, json_messages, message_data

#: Topic → (message encoding, schema name) the view advertises.
ADVERTISED = {
    "/rowsight/image": ("protobuf", "foxglove.CompressedImage"),
    "/rowsight/annotations": ("protobuf", "foxglove.ImageAnnotations"),
    "/rowsight/field_map": ("protobuf", "foxglove.SceneUpdate"),
    "/rowsight/nozzles": ("protobuf", "foxglove.SceneUpdate"),
    TF_TOPIC: ("protobuf", "foxglove.FrameTransforms"),
    "/rowsight/detections": ("cdr", "vision_msgs/msg/Detection2DArray"),
    "/rowsight/tracks": ("cdr", "vision_msgs/msg/Detection2DArray"),
    "/rowsight/odometry": ("cdr", "nav_msgs/msg/Odometry"),
    "/rowsight/row_estimate": ("cdr", "std_msgs/msg/Float64MultiArray"),
    "/rowsight/gantry": ("protobuf", "foxglove.SceneUpdate"),
    "/rowsight/cmd_vel": ("cdr", "geometry_msgs/msg/Twist"),
    "/rowsight/cmd_reason": ("cdr", "std_msgs/msg/String"),
    "/rowsight/gantry/tool": ("cdr", "geometry_msgs/msg/PointStamped"),
}


@pytest.fixture
def view():
    pytest.importorskip("foxglove", reason="foxglove-sdk (the live extra) is not installed")
    with LiveView(port=0) as v:
        yield v


def connect(view: LiveView) -> tuple[FoxgloveClient, dict[str, dict]]:
    client = FoxgloveClient(view.port)
    frames = client.until(lambda fr: set(channels(fr)) >= set(ADVERTISED))
    return client, frames


def test_serves_the_foxglove_protocol_on_localhost(view: LiveView) -> None:
    client, frames = connect(view)
    try:
        assert client.response_head.startswith("HTTP/1.1 101")
        assert client.subprotocol in SUBPROTOCOLS
        assert json_messages(frames, "serverInfo")[0]["name"] == "rowsight"
        adv = channels(frames)
        assert {t: (c["encoding"], c["schemaName"]) for t, c in adv.items()} == ADVERTISED
        tracks = adv["/rowsight/tracks"]
        assert tracks["schemaEncoding"] == "ros2msg" and "string id" in tracks["schema"]
    finally:
        client.close()
    assert (DEFAULT_HOST, DEFAULT_PORT) == ("127.0.0.1", LIVE_DEFAULT_PORT)


def test_logged_frames_reach_a_subscriber(view: LiveView) -> None:
    client, frames = connect(view)
    try:
        adv = channels(frames)
        subs = {topic: k for k, topic in enumerate(ADVERTISED, start=1)}
        client.send_json({"op": "subscribe", "subscriptions": [{"id": k, "channelId": adv[t]["id"]}
                                                               for t, k in subs.items()]})
        got: dict[int, list[tuple[int, bytes]]] = {}

        def every_topic(fr: list) -> bool:
            for sub, t_ns, payload in message_data(fr):
                got.setdefault(sub, []).append((t_ns, payload))
            fr.clear()
            return set(got) >= set(subs.values())

        for _ in range(20):  # subscribing takes effect asynchronously: log until every channel delivered
            for k in range(3):
                view(frame_results(k))
            try:
                client.until(every_topic)
                break
            except TimeoutError:
                continue
        t_ns, payload = got[subs["/rowsight/tracks"]][-1]
        msg = typestore().deserialize_cdr(payload, "vision_msgs/msg/Detection2DArray")
        assert [d.id for d in msg.detections] == ["5", "9"]
        assert t_ns in {frame_results(k).t_ns for k in range(3)}
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t_ns
        image = got[subs["/rowsight/image"]][0][1]
        assert b"jpeg" in image and b"\xff\xd8" in image
    finally:
        client.close()


def test_a_busy_port_is_one_line(view: LiveView) -> None:
    with pytest.raises(InputError, match="a free port") as err:
        LiveView(port=view.port)
    assert "\n" not in str(err.value)


def test_missing_foxglove_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove → ImportError
    with pytest.raises(RowsightError, match=r'pip install "rowsight\[live\]"') as err:
        LiveView(port=0)
    assert "\n" not in str(err.value)


def test_cli_live_without_foxglove_exits_2_with_one_line(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    from rowsight.cli.main import main

    monkeypatch.setitem(sys.modules, "foxglove", None)
    (tmp_path / "img1").mkdir()
    with pytest.raises(SystemExit) as ex:
        main(["track", str(tmp_path), "--out", str(tmp_path / "t.txt"), "--live"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and 'pip install "rowsight[live]"' in err
    assert not (tmp_path / "t.txt").exists()


@pytest.mark.parametrize("args, expanded", [
    (["track", "S", "--live"], ["track", "S", "--live", "8765"]),
    (["track", "--live", "S", "--out", "t"], ["track", "--live", "8765", "S", "--out", "t"]),
    (["track", "S", "--live", "9000"], ["track", "S", "--live", "9000"]),
    (["track", "S", "--live", "0"], ["track", "S", "--live", "0"]),
    (["track", "S", "--live=9001"], ["track", "S", "--live=9001"]),
    (["track", "S", "--live", "--out", "t"], ["track", "S", "--live", "8765", "--out", "t"]),
    (["track", "--", "--live"], ["track", "--", "--live"]),
    (["track", "S"], ["track", "S"]),
])
def test_live_takes_an_optional_port(args: list[str], expanded: list[str]) -> None:
    assert expand_port_flags(args) == expanded


@pytest.mark.parametrize("args, expanded", [
    (["spray", "S", "--console", "--live"], ["spray", "S", "--console", "8080", "--live", "8765"]),
    (["spray", "S", "--console", "9100", "--out", "o"], ["spray", "S", "--console", "9100", "--out", "o"]),
    (["console", "--port", "9000"], ["console", "--port", "9000"]),  # the command itself is no flag
])
def test_the_console_flag_takes_an_optional_port_too(args: list[str], expanded: list[str]) -> None:
    from rowsight.cli.console import CONSOLE_DEFAULT_PORT, CONSOLE_FLAG

    assert expand_port_flags(args, {"--live": LIVE_DEFAULT_PORT, CONSOLE_FLAG: CONSOLE_DEFAULT_PORT}) == expanded


def test_field_map_sends_changed_plants_only() -> None:
    from rowsight.io.overlay import FieldMap

    fm = FieldMap()
    a = fm.update(frame_results(0).tracks)
    b = fm.update(frame_results(0).tracks)
    c = fm.update(frame_results(0).tracks, treated=frozenset({9}))
    assert a.ids.tolist() == [5, 9] and len(b) == 0 and c.ids.tolist() == [9] and c.status.tolist() == [2]
    np.testing.assert_allclose(fm.plants().radius_m, [0.04, 0.06])


def test_track_cli_serves_the_live_view(tmp_path: Path) -> None:
    pytest.importorskip("foxglove", reason="foxglove-sdk (the live extra) is not installed")
    from typer.testing import CliRunner

    from rowsight.cli.main import app
    from rowsight.sim.topdown import TopDownSimulator, write_sequence

    seq = write_sequence(TopDownSimulator(width_px=202, height_px=270, fx_px=320.0).run("straight", seed=1, frames=3),
                         tmp_path / "seq")
    res = CliRunner().invoke(app, ["track", str(seq), "--out", str(tmp_path / "t.txt"), "--live", "0"])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if ln.startswith("live view: "))
    assert line.startswith("live view: ws://127.0.0.1:") and int(line.split(":")[3].split()[0]) > 0
    assert (tmp_path / "t.txt").is_file()
