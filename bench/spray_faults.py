"""Fault injection, more repetitions than the test: SIGKILL ``rowsight spray`` at random points, restart it.

Each repetition simulates a back-and-forth run, sprays it once uninterrupted (the reference) and once with
*kills* SIGKILLs at random committed frames (plus a random few milliseconds), restarting after each; then
compares treatments, valve events and plant positions with the reference and runs the ledger's own check.

    python bench/spray_faults.py --repeats 3 --kills 30 --markdown bench/results/spray_faults.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.act.kill_harness import kill_and_resume

from rowsight.sim.topdown import TopDownSimulator, write_sequence


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--kills", type=int, default=30)
    p.add_argument("--frames", type=int, default=400)
    p.add_argument("--markdown", type=Path)
    a = p.parse_args(argv)
    lines = ["| repetition (sim seed) | kills | distinct kill frames | plants sprayed twice | treatments lost | "
             "treatments extra | identical treatments | identical valve events | identical plant positions | "
             "ledger check | seconds |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    bad = 0
    for r in range(a.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            seq = Path(tmp) / "seq"
            write_sequence(TopDownSimulator().run("back-and-forth", seed=10 + r, frames=a.frames), seq)
            rep = kill_and_resume(seq, Path(tmp) / "work", kills=a.kills, seed=r)
        ok = (rep.double_sprayed == 0 and not rep.lost_treatments and not rep.extra_treatments
              and rep.treatments_match and rep.events_match and rep.plants_match and rep.check_ok)
        bad += not ok
        lines.append(f"| {r} ({10 + r}) | {rep.kills} | {len(set(rep.kill_frames))} | {rep.double_sprayed} | "
                     f"{len(rep.lost_treatments)} | {len(rep.extra_treatments)} | {rep.treatments_match} | "
                     f"{rep.events_match} | {rep.plants_match} | {'ok' if rep.check_ok else rep.problems} | "
                     f"{rep.seconds:.0f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    if a.markdown:
        a.markdown.parent.mkdir(parents=True, exist_ok=True)
        a.markdown.write_text(text + "\n")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
