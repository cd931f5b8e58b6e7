"""``--report PATH`` of the ``rowsight eval`` commands, and the command line each report shows to reproduce it."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

#: The option every ``rowsight eval`` command takes (a self-contained HTML page with plots).
ReportOption = Annotated[Path | None, typer.Option(
    "--report", help="Also write a self-contained HTML report with plots here (opens offline).")]


def command_line(ctx: typer.Context) -> str:
    """The running command as the user would type it: ``rowsight eval …`` with the arguments and the flags given
    on the command line (defaults left out), shell-quoted.

    Args:
        ctx: The command's context (a ``ctx: typer.Context`` parameter of the command).
    """
    words = ["rowsight", *ctx.command_path.split()[1:]]
    for param in ctx.command.params:
        name = param.name or ""
        source = ctx.get_parameter_source(name)
        if source is None or source.name != "COMMANDLINE":
            continue
        value = ctx.params.get(name)
        if param.param_type_name == "argument":
            words.append(str(value))
            continue
        opts, secondary = list(getattr(param, "opts", [])), list(getattr(param, "secondary_opts", []))
        if getattr(param, "is_flag", False):
            words.append(opts[0] if value or not secondary else secondary[0])
            continue
        for v in value if getattr(param, "multiple", False) else [value]:
            words += [opts[0], str(v)]
    return " ".join(shlex.quote(w) for w in words)
