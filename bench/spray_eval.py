"""Spray-once evaluation in simulation: coverage, double sprays, chemical use, and the every-detection baseline.

For each scenario and seed: simulate the sequence, run ``rowsight spray`` on it (the ``crops`` detector,
``fieldmap`` tracker, default boom, SQLite ledger), score ``valve_events.csv`` against the true poses and
plant discs (:mod:`rowsight.eval.spray`), and score a sprayer without tracking that sprays every detection
in every frame (perfect detections and timing) on the same run.

    python bench/spray_eval.py --scenarios back-and-forth stop-and-go --seeds 0 1 2 \\
        --markdown bench/results/spray_eval.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.apps.spray import evaluate_baseline_run, evaluate_spray_run, run_spray
from rowsight.sim.topdown import TopDownSimulator, write_sequence


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["back-and-forth", "stop-and-go"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    rows = []
    results = {}
    for sc in a.scenarios:
        for seed in a.seeds:
            with tempfile.TemporaryDirectory() as tmp:
                seq = Path(tmp) / "seq"
                write_sequence(TopDownSimulator().run(sc, seed=seed), seq)
                run_spray(seq, f"sqlite:///{Path(tmp) / 'ledger.db'}", Path(tmp) / "out")
                ev = evaluate_spray_run(seq, Path(tmp) / "out" / "valve_events.csv")
                base = evaluate_baseline_run(seq)
            results[f"{sc}/{seed}"] = {"rowsight": ev.as_dict(per_plant=False),
                                       "baseline": base.as_dict(per_plant=False)}
            rows.append((sc, seed, ev, base))
            print(f"{sc} seed {seed}: eligible {ev.eligible}, ≥95 % {ev.covered_95}, double {ev.double_sprayed}, "
                  f"missing {ev.sprays_missing}; baseline double {base.double_sprayed}")
    head = ["scenario", "seed", "crops", "eligible", "coverage ≥ 95 %", "mean coverage", "double-sprayed",
            "sprays missing every plant", "cut by the end of the run", "chemical (ml)", "% of blanket",
            "baseline double-sprayed", "baseline chemical (ml)", "baseline % of blanket"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for sc, seed, ev, base in rows:
        cells = [sc, seed, ev.crops, ev.eligible, f"{ev.covered_95} ({100 * ev.covered_95_fraction:.1f} %)",
                 f"{100 * ev.mean_coverage:.1f} %", ev.double_sprayed, f"{ev.sprays_missing} of {ev.sprays}",
                 ev.sprays_cut_at_end, f"{ev.chemical_ml:.1f}", f"{100 * ev.chemical_vs_blanket:.1f}",
                 base.double_sprayed, f"{base.chemical_ml:.1f}", f"{100 * base.chemical_vs_blanket:.1f}"]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    text = "\n".join(lines)
    emit(text, a.markdown, a.json, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
