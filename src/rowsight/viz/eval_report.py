"""The one look of every ``rowsight eval … --report PATH`` page, built on :class:`rowsight.viz.report.HtmlReport`.

A page has the title, a summary table of the headline metrics (as the command printed them), sections with
SVG charts (:mod:`rowsight.viz.plots`) and per-item tables (per sequence, per image, per plant), and at the
end the command line that produced it and rowsight's version. Everything is inline: the file opens offline.
This module only draws what it is given (plain numbers and strings); the metrics come from :mod:`rowsight.eval`
through the apps layer (:mod:`rowsight.apps.eval_reports`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from rowsight import __version__
from rowsight.viz.report import HtmlReport


def fmt(value: object, digits: int = 3) -> str:
    """A metric for a table cell: floats with *digits* decimals (``—`` for NaN or ``None``), the rest as text."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


class EvalReport(HtmlReport):
    """An evaluation report page: headline summary first, then sections, the command line last.

    Args:
        title: The page title (``rowsight eval mot — 3 sequences``).
        headline: Metric name → value shown in the summary table, in order (strings are shown as given:
            format them as the command prints them).
        command: The command line that produced the page (shown at the end to reproduce it).
        intro: An optional sentence under the title (what was scored against what).
    """

    def __init__(self, title: str, headline: Mapping[str, object], *, command: str, intro: str = "") -> None:
        super().__init__(title)
        self.command = command
        if intro:
            self.paragraph(intro)
        self.table(["metric", "value"], [[k, fmt(v)] for k, v in headline.items()])

    def section(self, title: str, note: str = "") -> None:
        """Start a section: a heading and an optional small note under it."""
        self.heading(title)
        if note:
            self.paragraph(note, small=True)

    def chart(self, svg: str) -> None:
        """One chart (an SVG string from :mod:`rowsight.viz.plots`)."""
        self.svg(svg)

    def item_table(self, key: str, rows: Mapping[str, Mapping[str, object]], digits: int = 3) -> None:
        """A table with one row per item (sequence, image, plant): *key* names the first column, the others
        are the union of the items' fields in order."""
        columns = list(dict.fromkeys(c for r in rows.values() for c in r))
        self.table([key, *columns], [[name, *(fmt(r.get(c), digits) for c in columns)] for name, r in rows.items()])

    def columns_table(self, columns: Mapping[str, Sequence[object]], digits: int = 3) -> None:
        """A table given column by column (equal lengths): header = the keys."""
        cols = list(columns.values())
        n = min((len(c) for c in cols), default=0)
        self.table(list(columns), [[fmt(c[i], digits) for c in cols] for i in range(n)])

    def render(self) -> str:
        """The page, with the reproduce section (command line, version) last."""
        body = list(self._parts)
        self.heading("Reproduce")
        self.code(self.command)
        self.paragraph(f"rowsight {__version__}", small=True)
        try:
            return super().render()
        finally:
            self._parts = body
