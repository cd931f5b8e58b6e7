"""``rowsight console``: the operator console over a ledger (the ``console`` extra); ``--console [PORT]`` for
``rowsight spray``: the console attached to the run."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from rowsight.console.attach import AttachedConsole


#: The console's port (``rowsight console --port``), and that of ``rowsight spray --console`` given alone
#: (``rowsight.cli.sink_options.expand_port_flags`` fills it in).
CONSOLE_FLAG, CONSOLE_DEFAULT_PORT = "--console", 8080


def console(
    ledger: Annotated[str, typer.Option("--ledger", help="Ledger URL (sqlite:///path.db or postgresql://…).")],
    port: Annotated[int, typer.Option("--port", help="TCP port.")] = CONSOLE_DEFAULT_PORT,
    host: Annotated[str, typer.Option("--host", help="Address to bind; loopback by default (another "
                                                     "address exposes the console to that network).")] = "127.0.0.1",
    token: Annotated[str | None, typer.Option(
        "--token", envvar="ROWSIGHT_CONSOLE_TOKEN",
        help="Token every control needs (Authorization: Bearer TOKEN); generated and printed when not given.",
        show_default=False)] = None,
    field: Annotated[str | None, typer.Option("--field", help="Field shown first (default: the latest run's).")]
    = None,
) -> None:
    """Serve the operator console: the plant ledger and field map, runs, alarms, and the run controls
    (stop/start spraying, cart moved), recorded in the ledger. Every control needs the token."""
    from rowsight.act.ledger import open_ledger
    from rowsight.act.ledger.sqlite import path_from_url
    from rowsight.console.app import create_app
    from rowsight.console.server import ConsoleServer, generate_token, is_loopback
    from rowsight.core.errors import InputError

    if token is not None and not token.strip():
        raise InputError("--token", "a non-empty token", "an empty one")
    if ledger.lower().startswith("sqlite:") and not path_from_url(ledger).exists():
        raise InputError(path_from_url(ledger), "an existing ledger file (a run creates it; check the path)",
                         "no such file")
    with open_ledger(ledger):  # a bad URL, a foreign or damaged database: one line, exit 2, before serving
        pass
    secret = token.strip() if token is not None else generate_token()
    app = create_app(ledger, secret, field=field)
    server = ConsoleServer(app, host=host, port=port, log_level="warning")
    typer.echo(f"rowsight console on {server.url} (ledger {_shown(ledger)}); Ctrl-C stops it")
    if token is None:
        typer.echo(f"control token: {secret}  (or open {server.url}#token={secret})")
    if not is_loopback(host):
        typer.echo(f"warning: listening on {host}, not loopback: anyone who can reach it sees the ledger",
                   err=True)
    server.run()


def _shown(url: str) -> str:
    from rowsight.act.ledger import redact

    return redact(url)


#: ``--console [PORT]`` on ``rowsight spray``: the console attached to the run (its live camera included).
ConsoleOption = Annotated[int | None, typer.Option(
    CONSOLE_FLAG, metavar="[PORT]", min=0, max=65535,
    help=f"Also serve the operator console on http://127.0.0.1:PORT (default {CONSOLE_DEFAULT_PORT}; 0: any free "
         "port), attached to this run: "
         "its live camera with overlays, the ledger, the controls (the token is printed). Needs "
         "pip install \"rowsight[console]\".")]


@contextmanager
def attached_console(port: int | None, ledger: str, field: str | None, nozzles: Path | None,
                     echo: Callable[[str], None]) -> Iterator[AttachedConsole | None]:
    """The console attached to a run for ``--console PORT`` (None without it); says where and the token."""
    if port is None:
        yield None
        return
    from rowsight.act.spray import default_boom, load_boom
    from rowsight.console.attach import AttachedConsole

    boom = default_boom() if nozzles is None else load_boom(nozzles)
    token = os.environ.get("ROWSIGHT_CONSOLE_TOKEN") or None
    with AttachedConsole(ledger, port=port, field=field, nozzles=tuple(boom.indices), token=token) as con:
        echo(f"console: {con.url}" + ("" if token else f" (control token: {con.token}; or open "
                                                         f"{con.url}#token={con.token})"))
        yield con


def chain_sinks(*sinks: Callable[[Any], None] | None) -> Callable[[Any], None] | None:
    """One ``on_frame`` calling each given sink in order (None when none is given)."""
    given = [s for s in sinks if s is not None]
    if not given:
        return None
    if len(given) == 1:
        return given[0]

    def each(frame: Any) -> None:
        for sink in given:
            sink(frame)

    return each
