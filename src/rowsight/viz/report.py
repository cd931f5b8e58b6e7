"""A self-contained HTML report (inline CSS, SVG charts and base64 JPEG frames: viewable offline)."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.files import write_text_atomic

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:24px auto;max-width:1000px;color:#222}
h1{font-size:1.6em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}
th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}
figure{display:inline-block;margin:6px}figcaption{font-size:.85em;color:#555}
.small{color:#666;font-size:.85em}
pre{background:#f6f6f6;border:1px solid #ddd;padding:6px 10px;white-space:pre-wrap;word-break:break-all}
.ok{color:#2b8a3e;font-weight:bold}.fail{color:#c92a2a;font-weight:bold}
"""


class HtmlReport:
    """Accumulates sections and writes one HTML file with everything embedded."""

    def __init__(self, title: str) -> None:
        self.title = title
        self._parts: list[str] = []

    def heading(self, text: str) -> None:
        self._parts.append(f"<h2>{html.escape(text)}</h2>")

    def paragraph(self, text: str, small: bool = False) -> None:
        cls = ' class="small"' if small else ""
        self._parts.append(f"<p{cls}>{html.escape(text)}</p>")

    def table(self, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
        def cell(v: object) -> str:
            if isinstance(v, float):
                return f"{v:.3f}" if abs(v) < 1000 else f"{v:.0f}"
            return html.escape(str(v))

        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows)
        self._parts.append(f"<table><tr>{head}</tr>{body}</table>")

    def code(self, text: str) -> None:
        """A preformatted block (a command line, a file name)."""
        self._parts.append(f"<pre>{html.escape(text)}</pre>")

    def verdicts(self, checks: Mapping[str, bool]) -> None:
        """A two-column table of named pass/fail checks (floors), "met" in green, "NOT met" in red."""
        body = "".join(f"<tr><td>{html.escape(k)}</td><td class=\"{'ok' if v else 'fail'}\">"
                       f"{'met' if v else 'NOT met'}</td></tr>" for k, v in checks.items())
        self._parts.append(f"<table><tr><th>floor</th><th>result</th></tr>{body}</table>")

    def svg(self, svg: str) -> None:
        self._parts.append(f"<div>{svg}</div>")

    def images(self, images: Sequence[tuple[NDArray[np.uint8], str]], width_px: int = 300) -> None:
        figs = []
        for img, caption in images:
            scale = width_px / img.shape[1]
            small = cv2.resize(img, (width_px, round(img.shape[0] * scale)), interpolation=cv2.INTER_AREA)
            ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 85])
            if not ok:
                continue
            b64 = base64.b64encode(buf.tobytes()).decode()
            figs.append(f'<figure><img src="data:image/jpeg;base64,{b64}" width="{width_px}">'
                        f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        self._parts.append("<div>" + "".join(figs) + "</div>")

    def render(self) -> str:
        return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>"
                f"<style>{_CSS}</style></head><body><h1>{html.escape(self.title)}</h1>"
                + "".join(self._parts) + "</body></html>")

    def write(self, path: str | Path) -> None:
        """Write the page to *path* atomically (its folder is created)."""
        write_text_atomic(path, self.render(), "the report")
