"""Make the README's console screenshot (docs/img/console.png) from a real run: the simulator's straight
field, ``run_spray`` with the console attached (its live camera), the operator pressing stop over HTTP part
way, then headless Chromium on the console.

    python tools/console_screenshot.py [OUT.png]

Needs the ``console`` extra, Playwright, Pillow and Debian's ``chromium``; about ten seconds.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import httpx

from rowsight.apps.spray import SprayFrame, run_spray
from rowsight.cli.console import chain_sinks
from rowsight.console.attach import AttachedConsole
from rowsight.sim.topdown import TopDownSimulator, write_sequence

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
FRAMES, STOP_AT = 90, 60


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(tmp) / "straight"
        write_sequence(TopDownSimulator().run("straight", seed=3, frames=FRAMES), seq)
        url = f"sqlite:///{Path(tmp).resolve() / 'ledger.db'}"
        with AttachedConsole(url, port=0, field="default", min_interval_s=0.0) as con:
            def operator(sf: SprayFrame) -> None:
                if sf.frame == STOP_AT:
                    httpx.post(f"{con.url}api/control/stop", headers={"Authorization": f"Bearer {con.token}"},
                               json={"detail": "operator: person near the boom"}, timeout=5).raise_for_status()

            run_spray(seq, url, Path(tmp) / "out", run_name="row-07", odometry=seq / "odometry.csv",
                      on_frame=chain_sinks(con.on_frame, operator))
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1400, "height": 800})
                page.goto(con.url)
                page.wait_for_selector("body[data-loaded='true']")
                page.wait_for_function("() => document.getElementById('camera-img').complete")
                out.parent.mkdir(parents=True, exist_ok=True)
                png = page.screenshot()
                browser.close()
    _save_small(png, out)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")


def _save_small(png: bytes, out: Path) -> None:
    """Save the screenshot with a 256-colour palette (the README keeps it under ~200 KB)."""
    import io

    from PIL import Image

    Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(
        out, optimize=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img/console.png"))
