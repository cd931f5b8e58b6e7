"""The operator console's web app (FastAPI; the ``console`` extra, imported when the app is made).

Reads are open JSON (``GET /api/plants``, ``/api/runs``, ``/api/alarms``, ``/api/events``, ``/api/state``,
``/api/camera.jpg``); every control (``POST /api/control/stop|start|cart-moved``) needs
``Authorization: Bearer TOKEN``: a missing or malformed header is 401 (with ``WWW-Authenticate: Bearer``), a
wrong token 403, and a refused request writes nothing. An accepted control is one ``run_events`` row in the
ledger, which every robot of the field reads (:mod:`rowsight.act.ledger.events`). Static files come only
from the console's own folder, by exact name (:func:`rowsight.console.view.static_files`).
"""

import contextlib
import threading
from collections.abc import AsyncIterator, Callable
from typing import Any

from rowsight.act.ledger import Ledger, open_ledger
from rowsight.console import view
from rowsight.console.camera import LatestFrame
from rowsight.core.errors import InputError, RowsightError

#: Response headers on every answer: nothing from elsewhere, no framing, no sniffing, no caching of reads.
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data: blob:; style-src 'self'; "
                               "script-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


def import_fastapi() -> Any:
    """The ``fastapi`` module, or a one-line :class:`RowsightError` naming the extra."""
    try:
        import fastapi
    except ImportError:
        raise RowsightError('the operator console needs FastAPI and uvicorn: pip install "rowsight[console]"') \
            from None
    return fastapi


class LedgerPerThread:
    """One ledger connection per server thread (a ledger object belongs to one thread), opened on first use.

    Args:
        url: The ledger URL.
        opener: Opens a ledger (``open_ledger``).
    """

    def __init__(self, url: str, opener: Callable[[str], Ledger] = open_ledger) -> None:
        self.url, self._opener = url, opener
        self._local = threading.local()
        self._all: list[Ledger] = []
        self._lock = threading.Lock()

    def get(self) -> Ledger:
        """This thread's ledger."""
        led = getattr(self._local, "ledger", None)
        if led is None:
            led = self._local.ledger = self._opener(self.url)
            with self._lock:
                self._all.append(led)
        return led

    def close_all(self) -> None:
        """Close every connection (one that belongs to another thread is left to the process's exit)."""
        with self._lock:
            ledgers, self._all = self._all, []
        for led in ledgers:
            try:
                led.close()
            except Exception:  # e.g. SQLite refuses a close from another thread
                pass


def create_app(ledger_url: str, token: str, *, field: str | None = None, camera: LatestFrame | None = None,
               opener: Callable[[str], Ledger] = open_ledger) -> Any:
    """The console's FastAPI app.

    Args:
        ledger_url: The ledger to show and to record controls in (see :func:`rowsight.act.ledger.open_ledger`).
        token: The bearer token every control needs (non-empty).
        field: The field shown first (default: the latest run's).
        camera: The attached run's latest frame; None: ``/api/camera.jpg`` is 404 ("no run attached").
        opener: Opens the ledger (tests may count or wrap it).

    Raises:
        RowsightError: FastAPI is missing (names the extra); InputError for an empty token.
    """
    fastapi = import_fastapi()
    from fastapi import Request
    from fastapi.responses import FileResponse, JSONResponse, Response

    if not isinstance(token, str) or not token:
        raise InputError(None, "a non-empty console token", repr(token))
    pool = LedgerPerThread(ledger_url, opener)
    files = view.static_files()

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> AsyncIterator[None]:
        yield
        pool.close_all()

    app = fastapi.FastAPI(title="rowsight console", docs_url=None, redoc_url=None, openapi_url=None,
                          lifespan=lifespan)

    @app.middleware("http")
    async def headers(request: Any, call_next: Any) -> Any:
        response = await call_next(request)
        for k, v in SECURITY_HEADERS.items():
            response.headers.setdefault(k, v)
        return response

    @app.exception_handler(InputError)
    def bad_input(request: Any, exc: InputError) -> Any:
        return JSONResponse({"detail": " ".join(str(exc).split())}, status_code=400)

    def page(name: str) -> Any:
        path = files.get(name)
        if path is None:
            return JSONResponse({"detail": "not found"}, status_code=404)
        return FileResponse(path, media_type=view.MEDIA_TYPES[path.suffix])

    @app.get("/", include_in_schema=False)
    def index() -> Any:
        return page("index.html")

    @app.get("/static/{name}", include_in_schema=False)
    def static(name: str) -> Any:
        return page(name)

    @app.get("/api/plants")
    def plants(field: str | None = None) -> Any:
        return view.plant_rows(pool.get(), field)

    @app.get("/api/runs")
    def runs(field: str | None = None) -> Any:
        return view.run_rows(pool.get(), field)

    @app.get("/api/alarms")
    def alarms(field: str | None = None) -> Any:
        return view.alarm_rows(pool.get(), field)

    @app.get("/api/events")
    def events(field: str | None = None, since_id: int | None = None) -> Any:
        return [e.to_dict() for e in pool.get().events(field=field, since_id=since_id)][-view.MAX_ALARMS:]

    @app.get("/api/state")
    def state(field: str | None = None) -> Any:
        led = pool.get()
        shown = view.default_field(led, field)
        return {**view.field_state(led, shown), "fields": sorted({*view.fields_of(led), shown}),
                "camera": camera is not None, "controls": sorted(view.CONTROLS)}

    @app.get("/api/camera.jpg")
    def camera_jpg() -> Any:
        jpeg = camera.get() if camera is not None else None
        if jpeg is None:
            why = "no run attached" if camera is None else "no frame yet"
            return JSONResponse({"detail": why}, status_code=404)
        return Response(jpeg, media_type="image/jpeg")

    @app.post("/api/control/{name}")
    async def control(name: str, request: Request) -> Any:
        if name not in view.CONTROLS:
            return JSONResponse({"detail": f"unknown control {name!r}; one of {', '.join(view.CONTROLS)}"},
                                status_code=404)
        auth = view.check_bearer(request.headers.get("authorization"), token)
        if auth.status != 200:
            extra = {"WWW-Authenticate": "Bearer"} if auth.status == 401 else {}
            return JSONResponse({"detail": auth.reason}, status_code=auth.status, headers=extra)
        body = await _json_body(request)
        if isinstance(body, str):
            return JSONResponse({"detail": body}, status_code=400)
        return await _run_sync(lambda: _record(pool.get(), name, body, field))

    return app


async def _json_body(request: Any) -> dict[str, Any] | str:
    """The request's JSON object (``{}`` when empty), or a one-line reason it is not one."""
    import json

    raw = await request.body()
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw)
    except ValueError:
        return "the body must be a JSON object like {\"field\": \"north\", \"run_id\": 3}"
    if not isinstance(body, dict) or set(body) - {"field", "run_id", "detail"}:
        return "the body must be a JSON object with field, run_id and detail only"
    if body.get("run_id") is not None and (isinstance(body["run_id"], bool) or not isinstance(body["run_id"], int)):
        return "run_id must be an integer or null"
    return body


async def _run_sync(fn: Callable[[], Any]) -> Any:
    """Run a blocking ledger call in the server's thread pool."""
    from starlette.concurrency import run_in_threadpool

    return await run_in_threadpool(fn)


def _record(ledger: Ledger, name: str, body: dict[str, Any], field: str | None) -> dict[str, Any]:
    """Record one accepted control; returns the stored event and the field's new state."""
    fld = body.get("field") or view.default_field(ledger, field)
    event = ledger.record_event("control", view.CONTROLS[name], field=str(fld), run_id=body.get("run_id"),
                                detail=str(body.get("detail") or "console"))
    return {"event": event.to_dict(), "state": view.field_state(ledger, event.field)}


__all__ = ["SECURITY_HEADERS", "LedgerPerThread", "create_app", "import_fastapi"]
