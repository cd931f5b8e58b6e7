"""``rowsight weed`` and ``rowsight eval weeding``: the gantry weeding pipeline (paper 002) on one patch."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rowsight.cli.progress import progress_bar
from rowsight.cli.report_option import ReportOption, command_line
from rowsight.cli.sink_options import Live, OutBag, open_sinks


def weed(
    scene: Annotated[Path, typer.Argument(help="Scene folder (scene.json, top/rgb.png, top/depth.png).")],
    out: Annotated[Path, typer.Option("--out", help="Run folder: plan.json, cycle.json, path.csv, grasps.jsonl, "
                                                    "overlay.png, cycle.mp4, report.html, ledger.db.")],
    config: Annotated[Path | None, typer.Option(help="YAML with detector: and gantry: keys "
                                                     "(defaults: rowsight/configs/weeding.yaml).")] = None,
    strategy: Annotated[str, typer.Option(help="Pick order and bins: paper (detection order, back bins), "
                                               "nearest (nearest neighbour, nearest bin) or optimised "
                                               "(2-opt/or-opt tour over weeds and bins).")] = "optimised",
    ledger: Annotated[str | None, typer.Option(help="Ledger URL (default sqlite:///OUT/ledger.db); the same "
                                                    "ledger and run name resume a run.")] = None,
    run_name: Annotated[str | None, typer.Option(help="Run name (default: the scene folder's name).")] = None,
    field: Annotated[str | None, typer.Option(help="Ledger field, one per patch (default patch/<scene>).")] = None,
    gantry: Annotated[str, typer.Option(help="simulated (simulated scenes) or grbl (needs a wrist camera: "
                                             "the Python API).")] = "simulated",
    port: Annotated[str | None, typer.Option(help="Serial port of the GRBL controller.")] = None,
    video: Annotated[bool, typer.Option("--video/--no-video", help="Write cycle.mp4.")] = True,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Find crops and weeds in the top camera's RGB-D, plan the picks, run the weeding cycle, write the report.

    With --out-bag/--live: the top image with the plan's overlay, then the gantry (tool, gripper, each target's
    state) over the cycle's clock on /rowsight/gantry.

    Example: rowsight simulate weeding --seed 3 --out runs/patch3 && rowsight weed runs/patch3 --out runs/weed3
    """
    from rowsight.apps.weed import run_weeding
    from rowsight.apps.weed_results import paced

    with open_sinks(out_bag, live, typer.echo) as sinks, progress_bar("weeding") as progress:
        # the simulated clock runs faster than real time: a live view replays the cycle at the gantry's pace
        on_frame = (paced(sinks) if live is not None else sinks) if sinks else None
        result = run_weeding(scene, out, config_path=config, strategy=strategy, ledger_url=ledger,
                             run_name=run_name, field_name=field, gantry=gantry, port=port, video=video,
                             progress=progress, on_frame=on_frame)
    typer.echo(result.summary())


def eval_weeding(
    ctx: typer.Context,
    gt: Annotated[Path, typer.Option("--gt", help="Simulated scene folder (with gt/).")],
    run: Annotated[Path, typer.Option("--run", help="The run folder rowsight weed wrote.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the evaluation as JSON.")] = None,
    report: ReportOption = None,
) -> None:
    """Crops damaged, weeds picked, weeds/min, weed over-estimation, detection and identification rates."""
    from rowsight.apps.common import write_json
    from rowsight.eval.weeding import evaluate_weeding

    ev = evaluate_weeding(gt, run)
    typer.echo(f"plants detected {ev.plants_detected_pct:.1f} %, crops identified {ev.crops_identified_pct:.1f} %, "
               f"weeds identified {ev.weeds_identified_pct:.1f} %")
    typer.echo(f"weed over-estimation {ev.weed_overestimation_pct:+.1f} % ({ev.weed_detections} weed detections "
               f"for {ev.weeds} weeds; {ev.extra_fragments} extra fragments)")
    typer.echo(f"weeds picked {ev.weeds_picked} of {ev.weeds} ({ev.weeds_picked_pct:.1f} %; "
               f"{ev.weeds_picked_reachable_pct:.1f} % of the {ev.weeds_reachable} tall enough to grasp), "
               f"crops damaged {ev.crops_damaged} of {ev.crops} ({ev.crops_damaged_pct:.1f} %), "
               f"{ev.weeds_per_min:.1f} weeds/min over {ev.cycle_s:.1f} s")
    typer.echo("floors: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in ev.floors.items()))
    if json_out is not None:
        write_json(json_out, ev.as_dict())
    if report is not None:
        from rowsight.apps.eval_reports import write_weeding_report

        write_weeding_report(report, ev, gt=gt, run=run, command=command_line(ctx))
