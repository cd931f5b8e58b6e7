"""Navigation commands (paper 003): ``rowsight vo``, ``rows``, ``navigate``, ``simulate corridor``,
``eval nav|vo|rows``. Each parses its flags and calls one app function; imports stay lazy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rowsight.cli.options import BAG_SOURCE_HELP, DepthTopicOption, OdometryTopicOption, TopicOption, bag_topics
from rowsight.cli.progress import progress_bar
from rowsight.cli.report_option import ReportOption, command_line
from rowsight.cli.sink_options import Live, OutBag, open_sinks


def vo(
    source: Annotated[Path, typer.Argument(help="Image folder (sorted by name) or video of a forward camera, "
                                                f"{BAG_SOURCE_HELP}.")],
    out: Annotated[Path, typer.Option("--out", help="TUM trajectory file (t x y z qx qy qz qw per frame).")],
    camera: Annotated[Path | None, typer.Option("--camera", help="Calibration YAML (OpenCV or ROS) with "
                                                                 "T_robot_camera: the known height and pitch give "
                                                                 "the metric scale (default: calib.yaml beside "
                                                                 "the source, or a bag's CameraInfo with its "
                                                                 "/tf_static mounting).")] = None,
    topic: TopicOption = None,
    depth_topic: DepthTopicOption = None,
    odometry_topic: OdometryTopicOption = None,
    fps: Annotated[float | None, typer.Option(help="Frame rate for image folders (default: the source's "
                                                   "time stamps; a video's own rate).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML with VOConfig keys.")] = None,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Monocular visual odometry: the robot's pose per frame, metric from the camera's height and pitch.

    Example: rowsight simulate corridor --seed 3 --out seq3 && rowsight vo seq3/rgb --camera seq3/calib.yaml
    --fps 10 --out traj.txt
    """
    from rowsight.apps.vo import run_vo

    topics = bag_topics(topic, depth_topic, odometry_topic)
    with open_sinks(out_bag, live, typer.echo, source, topics) as sinks, progress_bar("vo") as progress:
        summary = run_vo(source, camera, out, fps=fps, config_path=config, progress=progress, topics=topics,
                         on_frame=sinks or None)
    typer.echo(summary)


def rows(
    source: Annotated[Path, typer.Argument(help="Image folder (sorted by name), a single image, a video "
                                                f"{BAG_SOURCE_HELP}.")],
    out: Annotated[Path, typer.Option("--out", help="OUT.csv: the per-frame table frame,heading_rad,offset_m,"
                                                    "confidence,row_lost (needs --camera); otherwise a folder "
                                                    "that gets rows.json (and rows.csv with a camera).")],
    topic: TopicOption = None,
    depth_topic: DepthTopicOption = None,
    odometry_topic: OdometryTopicOption = None,
    camera: Annotated[Path | None, typer.Option("--camera", help="Calibration YAML with T_robot_camera; needed "
                                                                  "for heading and offset in metres.")] = None,
    fps: Annotated[float | None, typer.Option(help="Frame rate for image folders (time stamps only).")] = None,
    detector: Annotated[str, typer.Option(help="Row detector: croprows (above-canopy forward cameras), comb "
                                               "(the classical baseline), corridor (under the canopy, metric) "
                                               "or paper-direction (paper 003, heading only).")] = "croprows",
    config: Annotated[Path | None, typer.Option(help="YAML with row_detector: {NAME: {...}}, filter: and vo: "
                                                     "sections.")] = None,
    per_frame: Annotated[bool, typer.Option("--per-frame", help="Heading and offset from each frame alone "
                                                                "(default for a sequence: tracked over time, "
                                                                "fused with visual odometry).")] = False,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Crop rows per image as polylines, and heading and lateral offset relative to them.

    Example: rowsight rows ../shared/data/crbd/Images --out rows_out ;
    rowsight rows seq3/rgb --camera seq3/calib.yaml --detector corridor --out rows.csv
    """
    from rowsight.apps.rows import run_rows

    topics = bag_topics(topic, depth_topic, odometry_topic)
    with open_sinks(out_bag, live, typer.echo, source, topics) as sinks, progress_bar("rows") as progress:
        summary = run_rows(source, out, camera_path=camera, fps=fps, detector=detector, config_path=config,
                           progress=progress, temporal=not per_frame, topics=topics, on_frame=sinks or None)
    typer.echo(summary)


def simulate_corridor(
    out: Annotated[Path, typer.Option("--out", help="Sequence folder: rgb/, labels/, poses.txt (TUM), calib.yaml, "
                                                    "truth.csv, scene.json.")],
    seed: Annotated[int, typer.Option(help="Random seed: the field, its look and the driven path.")] = 0,
    frames: Annotated[int | None, typer.Option(help="Frames to render (default: the config's).")] = None,
    distance: Annotated[float | None, typer.Option(help="Metres to drive (instead of --frames).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML with CorridorConfig keys.")] = None,
) -> None:
    """Render an under-canopy corridor drive with exact camera poses and per-pixel labels (sky, soil, stalk, leaf,
    weed, obstacle).

    Example: rowsight simulate corridor --seed 3 --out seq3
    """
    from rowsight.apps.simulate_corridor import simulate_corridor_sequence

    typer.echo(simulate_corridor_sequence(out, seed=seed, frames=frames, distance_m=distance, config_path=config))


def navigate(
    out: Annotated[Path, typer.Option("--out", help="Run folder: nav.csv, truth.txt and vo.txt (TUM), "
                                                    "navigate.mp4, report.html, metrics.json.")],
    sim: Annotated[bool, typer.Option("--sim", help="Drive the simulated corridor closed loop (the only "
                                                    "mode today).")] = False,
    seed: Annotated[int, typer.Option(help="Simulated field's seed.")] = 0,
    distance: Annotated[float, typer.Option(help="Metres to drive along the row.")] = 100.0,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the metrics here.")] = None,
    controller: Annotated[str | None, typer.Option(help="pid (paper 003), pure-pursuit or mpc "
                                                        "(default: the config's).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML with navigator:, controller:, corridor: keys "
                                                     "(defaults: rowsight/configs/navigate.yaml).")] = None,
    video: Annotated[bool, typer.Option("--video/--no-video", help="Write navigate.mp4.")] = True,
    out_bag: OutBag = None,
    live: Live = None,
    ledger: Annotated[str | None, typer.Option("--ledger", help="Ledger URL shared with rowsight console: row-lost "
                                                                "alarms are recorded there, and a console stop "
                                                                "halts the robot (and ends the simulated run).")
                      ] = None,
    field: Annotated[str, typer.Option(help="Field name in the ledger (with --ledger).")] = "default",
) -> None:
    """Follow the corridor between two crop rows from one front camera, closed loop in the simulator.

    Example: rowsight navigate --sim --seed 3 --distance 100 --out runs/nav3 --json nav3.json
    """
    from rowsight.core.errors import InputError

    if not sim:
        raise InputError("rowsight navigate", "--sim (closed loop in the simulated corridor; on a robot, run "
                         "rowsight rows and rowsight vo on its camera and feed the Python API's RowNavigator)",
                         "no --sim")
    from rowsight.apps.navigate import run_navigate

    with open_sinks(out_bag, live, typer.echo) as sinks, progress_bar("navigate") as progress:
        result = run_navigate(out, seed=seed, distance_m=distance, controller=controller, config_path=config,
                              json_out=json_out, video=video, progress=progress, on_frame=sinks or None,
                              ledger=ledger, field=field)
    typer.echo(result.summary())


def eval_nav(
    ctx: typer.Context,
    run: Annotated[Path, typer.Argument(help="Run folder rowsight navigate wrote (nav.csv).")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the metrics as JSON.")] = None,
    report: ReportOption = None,
) -> None:
    """Heading and lateral RMSE, interventions and distance per intervention of a closed-loop run."""
    from rowsight.apps.navigate import evaluate_run

    typer.echo(evaluate_run(run, json_out=json_out, report=report, command=command_line(ctx)))


def eval_vo(
    ctx: typer.Context,
    est: Annotated[Path, typer.Argument(help="Estimated TUM trajectory (rowsight vo).")],
    gt: Annotated[Path, typer.Argument(help="Ground-truth TUM trajectory (a corridor sequence's poses.txt).")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the metrics as JSON.")] = None,
    report: ReportOption = None,
) -> None:
    """ATE (SE(3)-aligned, metric), scale error, RPE and drift per 10 m of a VO trajectory."""
    from rowsight.apps.vo import run_eval_vo

    result = run_eval_vo(est, gt, json_out=json_out, report=report, command=command_line(ctx))
    typer.echo("  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in result.items()))


def eval_rows(
    ctx: typer.Context,
    pred: Annotated[Path, typer.Argument(help="rows.json (crbd, crdld) or rows.csv / OUT.csv (sequence) from "
                                              "rowsight rows.")],
    gt: Annotated[Path, typer.Option("--gt", help="CRBD or CRDLD folder, or a corridor sequence (truth.csv).")],
    kind: Annotated[str, typer.Option(help="crbd (CRDA), crdld (centre-line IoU and angle) or sequence "
                                           "(heading and offset RMSE against truth.csv).")] = "sequence",
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the metrics as JSON.")] = None,
    report: ReportOption = None,
) -> None:
    """Score detected rows: CRDA on CRBD, centre-line IoU and angle on CRDLD, heading and offset RMSE on a
    simulated sequence."""
    from rowsight.core.errors import InputError

    if kind == "sequence":
        from rowsight.apps.navigate import evaluate_row_table

        typer.echo(evaluate_row_table(pred, gt, json_out=json_out, report=report, command=command_line(ctx)))
        return
    if kind not in ("crbd", "crdld"):
        raise InputError("--kind", "crbd, crdld or sequence", repr(kind))
    from rowsight.apps.rows import run_eval_rows

    result = run_eval_rows(kind, gt, pred, json_out=json_out, report=report, command=command_line(ctx))
    typer.echo("  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in result.items()
                         if not isinstance(v, list | dict)))
