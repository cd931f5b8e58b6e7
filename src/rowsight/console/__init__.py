"""The operator console: a small web app over the ledger (``rowsight console --ledger URL``).

It shows the plant ledger and a field map by status, the runs, alarms and — attached to a run — the live
camera, and records the operator's controls (stop/start spraying, "cart moved" after a weeding patch) in
the ledger, where every robot of the field reads them (:mod:`rowsight.act.ledger.events`). FastAPI and
uvicorn (the ``console`` extra) are imported only when an app is made or served:
:func:`rowsight.console.app.create_app`, :class:`rowsight.console.server.ConsoleServer`. The page is plain
HTML, JavaScript and CSS from ``console/static/``: nothing is fetched from anywhere else.
"""
