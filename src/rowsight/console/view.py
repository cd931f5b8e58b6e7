"""What the operator console shows and does, without the web framework: ledger reads as JSON-ready
dicts, the controls it records, the token check and the static files it may serve.

A plant's ``status`` is the ledger's own word for its treatment (:data:`rowsight.act.ledger.TREATMENT_STATUSES`:
``planned`` — claimed, the valve not yet confirmed; ``sprayed`` — treated; ``failed`` — the driver faulted),
or ``untreated`` when no run holds a treatment of it. Plants are kept per run (a plant id is one run's
tracker id), so a plant row names its run; ``kind`` is the treatment kind (``spray``, ``weed``,
``fertilize``), None while untreated.
"""

from __future__ import annotations

import hmac
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rowsight.act.ledger import Ledger, RunEvent, spraying_stopped

#: The console's folder of static files (served by exact name only).
STATIC_DIR = Path(__file__).resolve().parent / "static"
#: Media types of the static files by suffix; files of other suffixes are never served.
MEDIA_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
               ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml", ".png": "image/png"}
#: Control endpoints (``POST /api/control/<name>``) → the ledger's control event name.
CONTROLS: dict[str, str] = {"stop": "stop", "start": "start", "cart-moved": "cart_moved"}
#: Status of a plant no run treats.
UNTREATED = "untreated"
#: Alarms listed by ``/api/alarms`` (newest last).
MAX_ALARMS = 200


def static_files(folder: Path = STATIC_DIR) -> dict[str, Path]:
    """The servable files: name → path, for the regular files directly in *folder* with a known suffix.

    A request names one of these exactly or gets 404: no path is ever joined from request input, so no
    ``..``, encoded or not, can leave the folder.
    """
    return {p.name: p for p in sorted(folder.iterdir())
            if p.is_file() and not p.is_symlink() and p.suffix in MEDIA_TYPES}


@dataclass(frozen=True)
class AuthResult:
    """The outcome of :func:`check_bearer`: HTTP status (200 when allowed) and a one-line reason."""

    status: int
    reason: str = ""


def check_bearer(header: str | None, token: str) -> AuthResult:
    """Check an ``Authorization`` header against the console's token (constant-time compare).

    Returns:
        200 for ``Bearer <token>``; 401 when the header is missing or not a bearer token; 403 for a wrong token.
    """
    if not header:
        return AuthResult(401, "this control needs the console's token (Authorization: Bearer TOKEN)")
    scheme, _, given = header.partition(" ")
    if scheme.lower() != "bearer" or not given.strip():
        return AuthResult(401, "expected Authorization: Bearer TOKEN")
    if not hmac.compare_digest(given.strip().encode(), token.encode()):
        return AuthResult(403, "wrong token: the control was refused and nothing was recorded")
    return AuthResult(200)


def fields_of(ledger: Ledger) -> list[str]:
    """The ledger's fields (of its runs and its events), sorted."""
    return sorted({r.field for r in ledger.runs()} | {e.field for e in ledger.events()})


def plant_rows(ledger: Ledger, field: str | None = None) -> list[dict[str, Any]]:
    """Every plant of *field* (all fields when None) with its status, by field, run and id."""
    out = []
    for fld in [field] if field is not None else fields_of(ledger):
        names = {r.run_id: r.name for r in ledger.runs(fld)}
        by_plant: dict[tuple[int, int], list[tuple[str, str]]] = {}
        for t in ledger.treatments(field=fld):
            by_plant.setdefault((t.run_id, t.plant_id), []).append((t.kind, t.status))
        for run_id in sorted(names):
            for p in ledger.plants(fld, run_id=run_id):
                done = by_plant.get((run_id, p.plant_id), [])
                out.append({
                    "id": p.plant_id, "run_id": run_id, "run": names[run_id], "field": fld,
                    "kind": done[0][0] if done else None, "status": done[0][1] if done else UNTREATED,
                    "treatments": [{"kind": k, "status": s} for k, s in done],
                    "x_field_m": p.x_field_m, "y_field_m": p.y_field_m, "radius_m": p.radius_m,
                    "class_id": p.class_id, "last_t_s": p.last_t_s,
                })
    return out


def run_rows(ledger: Ledger, field: str | None = None) -> list[dict[str, Any]]:
    """Every run (of *field*) with its last frame and whether the console's controls stop it."""
    events: dict[str, list[RunEvent]] = {}
    out = []
    for r in ledger.runs(field):
        if r.field not in events:
            events[r.field] = ledger.events(field=r.field, kind="control")
        out.append({"run_id": r.run_id, "field": r.field, "name": r.name, "last_frame": r.last_frame,
                    "stopped": spraying_stopped(events[r.field], r.run_id)})
    return out


def alarm_rows(ledger: Ledger, field: str | None = None) -> list[dict[str, Any]]:
    """The latest :data:`MAX_ALARMS` alarms (of *field*), oldest first."""
    return [e.to_dict() for e in ledger.events(field=field, kind="alarm")[-MAX_ALARMS:]]


def field_state(ledger: Ledger, field: str) -> dict[str, Any]:
    """One field's control state: stopped or not, the last control, and the weeding notice.

    ``notice`` is the last ``patch_done`` alarm when no ``cart_moved`` control came after it (the
    operator is to move the cart and acknowledge), else None.
    """
    events = ledger.events(field=field)
    controls = [e for e in events if e.kind == "control"]
    patch = next((e for e in reversed(events) if e.name == "patch_done"), None)
    moved = patch is not None and any(e.name == "cart_moved" and e.event_id > patch.event_id for e in controls)
    return {"field": field, "stopped": spraying_stopped(controls), "last_control": controls[-1].to_dict()
            if controls else None, "notice": patch.to_dict() if patch is not None and not moved else None,
            "last_event_id": events[-1].event_id if events else 0}


def default_field(ledger: Ledger, given: str | None) -> str:
    """The field the console shows first: *given*, else the latest run's field, else ``"default"``."""
    if given is not None:
        return given
    runs = ledger.runs()
    return runs[-1].field if runs else "default"


__all__ = ["CONTROLS", "MEDIA_TYPES", "STATIC_DIR", "UNTREATED", "AuthResult", "alarm_rows", "check_bearer",
           "default_field", "field_state", "fields_of", "plant_rows", "run_rows", "static_files"]
