"""Spray-once evaluation in simulation, worst case and spread over seeds.

Coverage, double sprays, chemical use and valve timing of ``rowsight spray``, and the every-detection baseline.

For each scenario and seed: simulate the sequence, run ``rowsight spray`` on it (the ``crops`` detector,
``fieldmap`` tracker, default boom, SQLite ledger) once per valve-timing setting, and score it against the
true poses and plant discs (:mod:`rowsight.eval.spray`) on the times the simulated valves *actually*
switched (``valve_actual.csv``; the planner's intended times are scored too). The simulated valves have the
boom's configured latency plus ``--latency-error-ms`` (what the planner does not know) and Gaussian jitter
of ``--jitter-ms``. Double sprays count one application per pass of the boom over a plant; the tracker ids
the spray app saw are scored with :mod:`rowsight.eval.spray_once` (merged ids: one id on several plants,
which treats only the first). A sprayer without tracking that sprays every detection in every frame
(perfect detections and timing) is scored on the same sequence.

    python bench/spray_eval.py --scenarios back-and-forth stop-and-go --seeds 0 1 2 \\
        --latency-error-ms 0 100 200 --jitter-ms 10 --markdown bench/results/spray_eval.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.act.spray import default_boom
from rowsight.apps.spray import SprayFrame, evaluate_baseline_run, evaluate_spray_run, run_spray
from rowsight.core.tracks import Tracks
from rowsight.eval.spray_once import spray_once_counts
from rowsight.io.mot import read_mot, tracks_to_mot
from rowsight.sim.topdown import TopDownSimulator, write_sequence


def spray_once(seq: Path, latency_error_s: float, jitter_s: float, seed: int, work: Path) -> dict[str, Any]:
    """One spray run on *seq* with the given valve timing; its evaluation (actual and intended valve times)
    and the spray-once counts of the tracker ids it saw."""
    boom = default_boom()
    opts = {"open_latency_s": max(boom.valve_open_latency_s + latency_error_s, 0.0),
            "close_latency_s": max(boom.valve_close_latency_s + latency_error_s, 0.0),
            "jitter_s": jitter_s, "seed": seed}
    tracks: dict[int, Tracks] = {}

    def keep(sf: SprayFrame) -> None:
        tracks[sf.frame] = sf.tracks

    run_spray(seq, f"sqlite:///{work / 'ledger.db'}", work / "out", driver_options=opts, on_frame=keep)
    events = work / "out" / "valve_events.csv"
    actual = evaluate_spray_run(seq, events)
    intended = evaluate_spray_run(seq, events, valve_times="intended")
    counts = spray_once_counts(read_mot(seq / "gt" / "gt.txt"), tracks_to_mot(tracks))
    return {"actual": actual, "intended": intended, "spray_once": counts, "driver": opts}


def _worst_plant(ev: Any) -> float:
    cov = [p.coverage for p in ev.plants if p.eligible]
    return min(cov) if cov else float("nan")


def _span(values: list[float], fmt: str = "{:.1f}") -> str:
    """``min–max`` of *values* (one value when they agree)."""
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}–{hi}"


def run_table(rows: list[dict[str, Any]]) -> list[str]:
    head = ["scenario", "seed", "latency error (ms)", "jitter (ms)", "crops", "eligible", "≥ 95 % covered (actual)",
            "≥ 95 % covered (intended)", "mean coverage", "worst plant", "double-sprayed", "sprayed in 2+ passes",
            "sprays missing every plant", "cut by the end", "merged ids", "tracker: missed", "tracker: twice+",
            "% of blanket", "baseline double-sprayed", "baseline % of blanket"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        ev, pl, so, base = r["actual"], r["intended"], r["spray_once"], r["baseline"]
        cells = [r["scenario"], r["seed"], f"{r['latency_error_ms']:g}", f"{r['jitter_ms']:g}", ev.crops, ev.eligible,
                 f"{ev.covered_95} ({100 * ev.covered_95_fraction:.1f} %)",
                 f"{pl.covered_95} ({100 * pl.covered_95_fraction:.1f} %)", f"{100 * ev.mean_coverage:.1f} %",
                 f"{100 * _worst_plant(ev):.1f} %", ev.double_sprayed, ev.sprayed_in_several_passes,
                 f"{ev.sprays_missing} of {ev.sprays}", ev.sprays_cut_at_end, so.merged_ids, so.missed,
                 so.sprayed_multiple, f"{100 * ev.chemical_vs_blanket:.1f}", base.double_sprayed,
                 f"{100 * base.chemical_vs_blanket:.1f}"]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return lines


def summary_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per scenario and valve timing, over the seeds: the worst case and the spread (min–max)."""
    head = ["scenario", "latency error (ms)", "jitter (ms)", "runs", "≥ 95 % covered: worst run",
            "≥ 95 % covered: min–max", "mean coverage: min–max", "worst plant (any run)", "double-sprayed: max",
            "sprayed in 2+ passes: max", "sprays missing every plant: max", "merged ids: max",
            "tracker missed: max", "% of blanket: min–max", "baseline double-sprayed: min–max"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups: dict[tuple[str, float, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["latency_error_ms"], r["jitter_ms"]), []).append(r)
    for (sc, err, jit), rs in groups.items():
        evs = [r["actual"] for r in rs]
        frac = [100 * e.covered_95_fraction for e in evs]
        worst = min(rs, key=lambda r: r["actual"].covered_95_fraction)
        cells = [sc, f"{err:g}", f"{jit:g}", len(rs),
                 f"{worst['actual'].covered_95} of {worst['actual'].eligible} (seed {worst['seed']})",
                 _span(frac, "{:.1f} %"), _span([100 * e.mean_coverage for e in evs], "{:.1f} %"),
                 f"{100 * min(_worst_plant(e) for e in evs):.1f} %", max(e.double_sprayed for e in evs),
                 max(e.sprayed_in_several_passes for e in evs), max(e.sprays_missing for e in evs),
                 max(r["spray_once"].merged_ids for r in rs), max(r["spray_once"].missed for r in rs),
                 _span([100 * e.chemical_vs_blanket for e in evs]),
                 _span([float(r["baseline"].double_sprayed) for r in rs], "{:.0f}")]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--scenarios", nargs="+", default=["back-and-forth", "stop-and-go"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--frames", type=int, help="frames per run (default: the scenario's length)")
    p.add_argument("--latency-error-ms", type=float, nargs="+", default=[0.0],
                   help="true valve latency minus the boom's configured one (open and close), ms; one run each")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="standard deviation of each switch's latency, ms")
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    rows: list[dict[str, Any]] = []
    results: dict[str, Any] = {}
    for sc in a.scenarios:
        for seed in a.seeds:
            with tempfile.TemporaryDirectory() as tmp:
                seq = Path(tmp) / "seq"
                write_sequence(TopDownSimulator().run(sc, seed=seed, frames=a.frames), seq)
                base = evaluate_baseline_run(seq)
                for k, err in enumerate(a.latency_error_ms):
                    work = Path(tmp) / f"timing{k}"
                    work.mkdir()
                    r = spray_once(seq, err / 1e3, a.jitter_ms / 1e3, seed, work)
                    r.update(scenario=sc, seed=seed, latency_error_ms=err, jitter_ms=a.jitter_ms, baseline=base)
                    rows.append(r)
                    ev, so = r["actual"], r["spray_once"]
                    results[f"{sc}/{seed}/{err:g}ms"] = {
                        "driver": r["driver"], "rowsight": ev.as_dict(per_plant=False),
                        "rowsight_intended_times": r["intended"].as_dict(per_plant=False),
                        "spray_once": {k: v for k, v in so.as_dict().items() if isinstance(v, int)},
                        "baseline": base.as_dict(per_plant=False)}
                    print(f"{sc} seed {seed} latency error {err:g} ms: eligible {ev.eligible}, ≥95 % "
                          f"{ev.covered_95} (intended {r['intended'].covered_95}), double {ev.double_sprayed}, "
                          f"missing {ev.sprays_missing}, merged ids {so.merged_ids}; baseline double "
                          f"{base.double_sprayed}", flush=True)
    boom = default_boom()
    note = (f"Seeds {' '.join(map(str, a.seeds))}; valve latency = the boom's configured one (open "
            f"{1e3 * boom.valve_open_latency_s:g} ms, close {1e3 * boom.valve_close_latency_s:g} ms) + the latency "
            f"error, jitter σ {a.jitter_ms:g} ms. Coverage is scored on the times the "
            "simulated valves actually switched. Double-sprayed: a crop with more than 2 % of its disc covered by "
            "two applications (one per pass of the boom over it; within a pass the strips of different nozzles "
            "are one). Merged ids: tracker ids on two or more true plants (each treats only its first; the "
            "others count as missed by the tracker).")
    cmd = "python bench/spray_eval.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = "\n".join([f"`{cmd}`", "", "Over seeds (worst case and spread):", "", *summary_table(rows), "",
                      "Every run:", "", *run_table(rows), "", note])
    emit(text, a.markdown, a.json, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
