"""Dependency-free SVG charts for the offline HTML reports (line, bar, grouped and stacked bar, histogram and
timeline charts)."""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence

import numpy as np

PALETTE = ("#2b8a3e", "#1c7ed6", "#e8590c", "#ae3ec9", "#f08c00", "#495057")


def _nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if not math.isfinite(lo) or not math.isfinite(hi):
        return [0.0]
    if hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=raw)
    start = math.floor(lo / step) * step
    ticks = [round(start, 10)]
    while ticks[-1] < hi - 1e-9 * step and len(ticks) < 21:  # the last tick at or above hi: data stay inside
        ticks.append(round(start + len(ticks) * step, 10))
    return ticks


def _finite_runs(xs: Sequence[float], ys: Sequence[float]) -> list[list[tuple[float, float]]]:
    """The points ``(x, y)`` split into runs of consecutive finite values."""
    runs: list[list[tuple[float, float]]] = [[]]
    for x, y in zip(xs, ys, strict=True):
        if math.isfinite(x) and math.isfinite(y):
            runs[-1].append((x, y))
        elif runs[-1]:
            runs.append([])
    return [r for r in runs if r]


def line_chart(
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    title: str,
    xlabel: str,
    ylabel: str,
    width: int = 640,
    height: int = 260,
    vlines: Sequence[float] = (),
) -> str:
    """An SVG line chart. *series*: label → (xs, ys); *vlines*: x values marked by dashed red lines (events)."""
    left, right, top, bottom = 56, 12, 28, 40
    xs_all = [x for xs, _ in series.values() for x in xs]
    ys_all = [y for _, ys in series.values() for y in ys if math.isfinite(y)]
    if not xs_all or not ys_all:
        return f'<svg width="{width}" height="40"><text x="4" y="24">{html.escape(title)}: no data</text></svg>'
    xt = _nice_ticks(min(xs_all), max(xs_all))
    yt = _nice_ticks(min(ys_all), max(ys_all))
    x0, x1, y0, y1 = xt[0], xt[-1], yt[0], yt[-1]
    pw, ph = width - left - right, height - top - bottom

    def sx(x: float) -> float:
        return left + (x - x0) / (x1 - x0 or 1) * pw

    def sy(y: float) -> float:
        return top + ph - (y - y0) / (y1 - y0 or 1) * ph

    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-size="11">',
             f'<text x="{left}" y="16" font-weight="bold">{html.escape(title)}</text>']
    for t in yt:
        parts.append(f'<line x1="{left}" x2="{left + pw}" y1="{sy(t):.1f}" y2="{sy(t):.1f}" stroke="#ddd"/>')
        parts.append(f'<text x="{left - 4}" y="{sy(t) + 4:.1f}" text-anchor="end">{t:g}</text>')
    for t in xt:
        parts.append(f'<text x="{sx(t):.1f}" y="{top + ph + 14}" text-anchor="middle">{t:g}</text>')
    for v in vlines:
        if x0 <= v <= x1:
            parts.append(f'<line x1="{sx(v):.1f}" x2="{sx(v):.1f}" y1="{top}" y2="{top + ph}" stroke="#e03131" '
                         'stroke-dasharray="4 3"/>')
    parts.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>')
    parts.append(f'<text x="{left + pw / 2}" y="{height - 6}" text-anchor="middle">{html.escape(xlabel)}</text>')
    parts.append(f'<text transform="translate(12,{top + ph / 2}) rotate(-90)" text-anchor="middle">'
                 f'{html.escape(ylabel)}</text>')
    for k, (label, (xs, ys)) in enumerate(series.items()):
        color = PALETTE[k % len(PALETTE)]
        for run in _finite_runs(xs, ys):  # a gap (NaN: unknown) breaks the line
            pts = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in run)
            parts.append(f'<polyline fill="none" stroke="{color}" stroke-width="1.6" points="{pts}"/>')
        parts.append(f'<text x="{left + 8 + 130 * k}" y="{top + 14}" fill="{color}">{html.escape(label)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def _svg_open(title: str, width: int, height: int, left: int) -> list[str]:
    return [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-size="11">',
            f'<text x="{left}" y="16" font-weight="bold">{html.escape(title)}</text>']


def _no_data(title: str, width: int) -> str:
    return f'<svg width="{width}" height="40"><text x="4" y="24">{html.escape(title)}: no data</text></svg>'


def _value_axis(parts: list[str], vmax: float, box: tuple[float, float, float, float], ylabel: str) -> float:
    """Grid lines, tick labels and the label of a value axis from 0 in the plot *box* (left, top, width,
    height, pixels); returns the axis' top value."""
    left, top, pw, ph = box
    yt = _nice_ticks(0.0, vmax) if math.isfinite(vmax) and vmax > 0 else [0.0, 1.0]  # all zero: a unit axis
    for t in yt:
        y = top + ph - t / yt[-1] * ph
        parts.append(f'<line x1="{left}" x2="{left + pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#ddd"/>')
        parts.append(f'<text x="{left - 4}" y="{y + 4:.1f}" text-anchor="end">{t:g}</text>')
    parts.append(f'<text transform="translate(12,{top + ph / 2}) rotate(-90)" text-anchor="middle">'
                 f'{html.escape(ylabel)}</text>')
    return yt[-1]


def bar_chart(values: Mapping[str, float], title: str, ylabel: str, width: int = 640, height: int = 240) -> str:
    """An SVG bar chart of label → value."""
    left, right, top, bottom = 56, 12, 28, 46
    if not values:
        return _no_data(title, width)
    pw, ph = width - left - right, height - top - bottom
    parts = _svg_open(title, width, height, left)
    ymax = _value_axis(parts, max(values.values()), (left, top, pw, ph), ylabel)
    n = len(values)
    bw = pw / n * 0.6
    for k, (label, v) in enumerate(values.items()):
        x = left + (k + 0.2) * pw / n
        h = v / ymax * ph
        color = PALETTE[k % len(PALETTE)]
        parts.append(f'<rect x="{x:.1f}" y="{top + ph - h:.1f}" width="{bw:.1f}" height="{h:.1f}" fill="{color}"/>')
        parts.append(f'<text x="{x + bw / 2:.1f}" y="{top + ph - h - 3:.1f}" text-anchor="middle">{v:.3g}</text>')
        parts.append(f'<text x="{x + bw / 2:.1f}" y="{top + ph + 14}" text-anchor="middle">{html.escape(label)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def _legend(parts: list[str], labels: Sequence[str], left: float, y: float) -> None:
    x = left + 8
    for k, label in enumerate(labels):
        color = PALETTE[k % len(PALETTE)]
        parts.append(f'<rect x="{x:.1f}" y="{y - 8:.1f}" width="9" height="9" fill="{color}"/>')
        parts.append(f'<text x="{x + 12:.1f}" y="{y:.1f}">{html.escape(label)}</text>')
        x += 22 + 6.5 * len(label)


def _series_names(groups: Mapping[str, Mapping[str, float]]) -> list[str]:
    return list(dict.fromkeys(k for inner in groups.values() for k in inner))


def grouped_bar_chart(groups: Mapping[str, Mapping[str, float]], title: str, ylabel: str, width: int = 640,
                      height: int = 260, xlabel: str = "") -> str:
    """SVG bars side by side: *groups* maps a group label (a sequence, a bin) → series → value; one colour per
    series (NaN values are left out)."""
    left, right, top, bottom = 56, 12, 40, 46
    names = _series_names(groups)
    vals = [v for inner in groups.values() for v in inner.values() if math.isfinite(v)]
    if not vals:
        return _no_data(title, width)
    pw, ph = width - left - right, height - top - bottom
    parts = _svg_open(title, width, height, left)
    ymax = _value_axis(parts, max(vals), (left, top, pw, ph), ylabel)
    if len(names) > 1:
        _legend(parts, names, left, top - 6)
    gw = pw / len(groups)
    bw = gw * 0.8 / len(names)
    show_values = len(groups) * len(names) <= 30
    for g, (label, inner) in enumerate(groups.items()):
        for k, name in enumerate(names):
            v = inner.get(name, math.nan)
            if not math.isfinite(v):
                continue
            x, h = left + g * gw + 0.1 * gw + k * bw, max(v, 0.0) / ymax * ph
            parts.append(f'<rect x="{x:.1f}" y="{top + ph - h:.1f}" width="{bw * 0.92:.1f}" height="{h:.1f}" '
                         f'fill="{PALETTE[k % len(PALETTE)]}"/>')
            if show_values:
                parts.append(f'<text x="{x + bw / 2:.1f}" y="{top + ph - h - 3:.1f}" text-anchor="middle" '
                             f'font-size="9">{v:.3g}</text>')
        parts.append(f'<text x="{left + (g + 0.5) * gw:.1f}" y="{top + ph + 14}" text-anchor="middle">'
                     f'{html.escape(label)}</text>')
    if xlabel:
        parts.append(f'<text x="{left + pw / 2}" y="{height - 6}" text-anchor="middle">{html.escape(xlabel)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def stacked_bar_chart(stacks: Mapping[str, Mapping[str, float]], title: str, ylabel: str, width: int = 640,
                      height: int = 260) -> str:
    """SVG stacked bars: *stacks* maps a bar label → part → value (≥ 0); one colour per part, the total on top."""
    left, right, top, bottom = 56, 12, 40, 46
    names = _series_names(stacks)
    totals = [sum(max(v, 0.0) for v in inner.values() if math.isfinite(v)) for inner in stacks.values()]
    if not stacks:
        return _no_data(title, width)
    pw, ph = width - left - right, height - top - bottom
    parts = _svg_open(title, width, height, left)
    ymax = _value_axis(parts, max(totals), (left, top, pw, ph), ylabel)
    _legend(parts, names, left, top - 6)
    gw = pw / len(stacks)
    for g, ((label, inner), total) in enumerate(zip(stacks.items(), totals, strict=True)):
        x, base = left + g * gw + 0.2 * gw, top + ph
        for k, name in enumerate(names):
            v = inner.get(name, 0.0)
            h = max(v, 0.0) / ymax * ph if math.isfinite(v) else 0.0
            if h > 0:
                parts.append(f'<rect x="{x:.1f}" y="{base - h:.1f}" width="{0.6 * gw:.1f}" height="{h:.1f}" '
                             f'fill="{PALETTE[k % len(PALETTE)]}"/>')
            base -= h
        parts.append(f'<text x="{x + 0.3 * gw:.1f}" y="{base - 3:.1f}" text-anchor="middle">{total:.3g}</text>')
        parts.append(f'<text x="{x + 0.3 * gw:.1f}" y="{top + ph + 14}" text-anchor="middle">'
                     f'{html.escape(label)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def histogram_chart(values: Sequence[float], edges: Sequence[float], title: str, xlabel: str,
                    ylabel: str = "count", width: int = 640, height: int = 240) -> str:
    """An SVG histogram of the finite *values* over the bins *edges* (``K + 1`` increasing values; values
    outside them are left out)."""
    v = np.asarray(values, dtype=np.float64)
    counts, e = np.histogram(v[np.isfinite(v)], bins=np.asarray(edges, dtype=np.float64))
    bins = {f"{lo:g}–{hi:g}": {ylabel: float(c)} for lo, hi, c in zip(e[:-1], e[1:], counts, strict=True)}
    return grouped_bar_chart(bins, title, ylabel, width=width, height=height, xlabel=xlabel)


def timeline_chart(lanes: Mapping[str, Sequence[tuple[float, float]]], title: str, xlabel: str,
                   width: int = 900, lane_px: int = 18) -> str:
    """An SVG timeline: one lane per label (a valve, a nozzle) with a bar per ``(start, end)`` interval."""
    left, right, top, bottom = 90, 12, 28, 40
    spans = [(a, b) for iv in lanes.values() for a, b in iv if math.isfinite(a) and math.isfinite(b)]
    if not spans:
        return _no_data(title, width)
    xt = _nice_ticks(min(a for a, _ in spans), max(b for _, b in spans))
    x0, x1 = xt[0], xt[-1]
    pw, ph = width - left - right, lane_px * len(lanes)
    height = top + ph + bottom

    def sx(x: float) -> float:
        return left + (x - x0) / (x1 - x0 or 1) * pw

    parts = _svg_open(title, width, height, left)
    for t in xt:
        parts.append(f'<line x1="{sx(t):.1f}" x2="{sx(t):.1f}" y1="{top}" y2="{top + ph}" stroke="#ddd"/>')
        parts.append(f'<text x="{sx(t):.1f}" y="{top + ph + 14}" text-anchor="middle">{t:g}</text>')
    for k, (label, iv) in enumerate(lanes.items()):
        y = top + k * lane_px
        parts.append(f'<text x="{left - 4}" y="{y + lane_px * 0.7:.1f}" text-anchor="end">{html.escape(label)}</text>')
        color = PALETTE[k % len(PALETTE)]
        for a, b in iv:
            parts.append(f'<rect x="{sx(a):.1f}" y="{y + 3}" width="{max(sx(b) - sx(a), 1.0):.1f}" '
                         f'height="{lane_px - 6}" fill="{color}"/>')
    parts.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>')
    parts.append(f'<text x="{left + pw / 2}" y="{height - 6}" text-anchor="middle">{html.escape(xlabel)}</text>')
    parts.append("</svg>")
    return "".join(parts)
