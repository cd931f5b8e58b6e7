"""``rowsight fertilize`` and ``rowsight eval fertilize``: plant-level fertilization (paper 001) along strips."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rowsight.cli.progress import progress_bar
from rowsight.cli.report_option import ReportOption, command_line
from rowsight.cli.sink_options import Live, OutBag, open_sinks


def fertilize(
    source: Annotated[Path, typer.Argument(help="Strips scene folder (scene.json, calib.yaml, rgb/, optional "
                                                "nir/ red/ depth/ ms_map/): rowsight simulate strips writes one.")],
    out: Annotated[Path, typer.Option("--out", help="Run folder: plants.csv, plan.json, trajectories.csv, "
                                                    "treatments.csv, run.json, overlay.png, fertilize.mp4, "
                                                    "report.html, ledger.db.")],
    config: Annotated[Path | None, typer.Option(help="YAML with characterizer:, fertilize: and map: keys "
                                                     "(defaults: rowsight/configs/fertilize.yaml).")] = None,
    order: Annotated[str | None, typer.Option(help="Treatment order: paper (nearest the arm's base axis first) "
                                                   "or optimised (shortest tour); default: the config's.")] = None,
    ndvi: Annotated[str, typer.Option(help="NDVI source for the need decision: bands (this pass's red and NIR), "
                                           "map (the earlier multispectral pass, registered), or auto "
                                           "(map when it registers, else bands).")] = "auto",
    ledger: Annotated[str | None, typer.Option(help="Ledger URL (default sqlite:///OUT/ledger.db); the same "
                                                    "ledger and run name resume a run.")] = None,
    run_name: Annotated[str | None, typer.Option(help="Run name (default: the scene folder's name).")] = None,
    field: Annotated[str | None, typer.Option(help="Ledger field (default strips/<scene>).")] = None,
    threads: Annotated[int | None, typer.Option(help="CPU threads for OpenCV (1: one core, as the speed floor "
                                                     "is measured).")] = None,
    video: Annotated[bool, typer.Option("--video/--no-video", help="Write fertilize.mp4.")] = True,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Detect and characterise each plant through the tilted camera, decide from NDVI, plan each plant's cone
    path, run the arm and record every plant fertilized in the ledger (exactly once, resumable).

    Example: rowsight simulate strips --seed 3 --out runs/strips3 && rowsight fertilize runs/strips3 --out runs/fert3
    """
    from rowsight.apps.fertilize import run_fertilize

    with open_sinks(out_bag, live, typer.echo) as sinks, progress_bar("fertilize") as progress:
        result = run_fertilize(source, out, config_path=config, order=order, ndvi_source=ndvi, ledger_url=ledger,
                               run_name=run_name, field_name=field, threads=threads, video=video,
                               progress=progress, on_frame=sinks or None)
    typer.echo(result.summary())


def eval_fertilize(
    ctx: typer.Context,
    gt: Annotated[Path, typer.Option("--gt", help="Simulated strips scene folder (with gt/).")],
    run: Annotated[Path, typer.Option("--run", help="The run folder rowsight fertilize wrote.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the evaluation as JSON.")] = None,
    report: ReportOption = None,
) -> None:
    """Class accuracy, radius and centre errors (paper eq. 2), ms per frame, fertilizer applied vs needed."""
    from rowsight.apps.common import write_json
    from rowsight.eval.fertilize import evaluate_fertilize
    from rowsight.io.fertilize_run import read_fertilize_run
    from rowsight.io.strips_scene import read_strips_scene

    ev = evaluate_fertilize(read_strips_scene(gt), read_fertilize_run(run))
    typer.echo(f"class accuracy {ev.class_accuracy:.3f} over {ev.plant_views} plant views "
               f"(recall {ev.recall:.3f}, precision {ev.precision:.3f})")
    typer.echo(f"e_R {ev.e_R_pct:.2f} %  e_X {ev.e_X_pct:.2f} %  e_Y {ev.e_Y_pct:.2f} %  "
               f"({ev.e_R_mm:.1f} / {ev.e_X_mm:.1f} / {ev.e_Y_mm:.1f} mm); {ev.ms_per_frame:.1f} ms per frame")
    typer.echo(f"fertilizer applied {ev.applied_ml:.0f} ml of {ev.needed_ml:.0f} ml needed; "
               f"{ev.plants_needing_treated} of {ev.plants_needing} needing plants treated, "
               f"{ev.plants_treated_not_needing} treated without need, {ev.treated_twice} treated twice")
    failed = [k for k, ok in ev.floors.items() if not ok]
    typer.echo("floors: all met" if not failed else f"floors not met: {', '.join(failed)}")
    if json_out is not None:
        write_json(json_out, ev.to_dict())
        typer.echo(f"wrote {json_out}")
    if report is not None:
        from rowsight.apps.eval_reports import write_fertilize_report

        write_fertilize_report(report, ev, gt=gt, run=run, command=command_line(ctx))
        typer.echo(f"wrote {report}")
