"""Entry point of the ``rowsight`` command.

Bad input raises :class:`rowsight.core.errors.RowsightError`; :func:`main` prints its one-line message
and exits with code 2 (``--debug`` shows the traceback too).
"""

from __future__ import annotations

import logging
import sys
import traceback
from pathlib import Path
from typing import Annotated

import typer

from rowsight.cli.calibrate import calibrate
from rowsight.cli.console import (
    CONSOLE_DEFAULT_PORT,
    CONSOLE_FLAG,
    ConsoleOption,
    attached_console,
    chain_sinks,
    console,
)
from rowsight.cli.fertilize import eval_fertilize, fertilize
from rowsight.cli.labels import labels_app
from rowsight.cli.nav import eval_nav, eval_rows, eval_vo, navigate, rows, simulate_corridor, vo
from rowsight.cli.options import BAG_SOURCE_HELP, DepthTopicOption, OdometryTopicOption, TopicOption, bag_topics
from rowsight.cli.progress import progress_bar
from rowsight.cli.report_option import ReportOption, command_line
from rowsight.cli.sink_options import (
    LIVE_DEFAULT_PORT,
    LIVE_FLAG,
    Live,
    OutBag,
    expand_port_flags,
    open_sinks,
    spray_sink,
)
from rowsight.cli.train import train_app
from rowsight.cli.weeding import eval_weeding, weed

app = typer.Typer(
    name="rowsight",
    help="Perception and task planning for row-crop field robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
simulate_app = typer.Typer(help="Render simulated fields with exact ground truth.", no_args_is_help=True)
app.add_typer(simulate_app, name="simulate")
eval_app = typer.Typer(help="Score results against ground truth.", no_args_is_help=True)
app.add_typer(eval_app, name="eval")
ledger_app = typer.Typer(help="Inspect and export the treatment ledger.", no_args_is_help=True)
app.add_typer(ledger_app, name="ledger")
app.add_typer(train_app, name="train")
app.add_typer(labels_app, name="labels")
app.command("calibrate")(calibrate)
app.command("weed")(weed)
app.command("console")(console)
eval_app.command("weeding")(eval_weeding)
app.command("fertilize")(fertilize)
eval_app.command("fertilize")(eval_fertilize)
app.command("vo")(vo)
app.command("rows")(rows)
app.command("navigate")(navigate)
simulate_app.command("corridor")(simulate_corridor)
eval_app.command("nav")(eval_nav)
eval_app.command("vo")(eval_vo)
eval_app.command("rows")(eval_rows)

_STATE = {"debug": False}


def _print_version(value: bool) -> None:
    """``--version``: print the installed package's version and exit 0."""
    if value:
        from importlib import metadata

        try:
            version = metadata.version("rowsight")
        except metadata.PackageNotFoundError:
            version = "0+unknown (not installed: pip install .)"
        typer.echo(f"rowsight {version}")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="More log output.")] = False,
    version: Annotated[bool, typer.Option("--version", help="Print rowsight's version and exit.",
                                          is_eager=True, callback=_print_version)] = False,
) -> None:
    _STATE["debug"] = debug
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(levelname)s: %(message)s",
        stream=sys.stderr,
    )
    logging.captureWarnings(True)


def _echo(text: str) -> None:
    typer.echo(text)


def _warn(text: str) -> None:
    """A warning the user must see (stderr, one line, highlighted)."""
    typer.secho(f"warning: {' '.join(text.split())}", err=True, fg=typer.colors.YELLOW)


@simulate_app.command("topdown")
def simulate_topdown(
    out: Annotated[Path, typer.Option("--out", help="Output sequence folder (MOTChallenge layout).")],
    scenario: Annotated[str, typer.Option(help="straight, back-and-forth, stop-and-go or leave-reenter.")] = "straight",
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives the same sequence.")] = 0,
    frames: Annotated[int | None, typer.Option(help="Number of frames (default: the scenario's length).")] = None,
    crop: Annotated[str | None, typer.Option(help="Crop kind: lettuce, cabbage, oakleaf, endive or spinach "
                                                  "(default: the config's, else lettuce; overrides --look).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML file with TopDownSimConfig keys.")] = None,
    look: Annotated[str, typer.Option(help="default: the config's look (LettuceMOT-like); random: a whole field "
                                           "look drawn from --look-seed (crop species, leaf colour and form, "
                                           "growth stage, soil, 640x480-1920x1080 portrait or landscape, camera "
                                           "height 0.8-2 m, 2-4 rows, weeds, residue, light).")] = "default",
    look_seed: Annotated[int | None, typer.Option(help="Seed of the random look (implies --look random; "
                                                       "default: --seed). The same look seed is the same field "
                                                       "look whatever --seed and --scenario.")] = None,
    min_visibility: Annotated[float, typer.Option(help="Leave crops less visible than this fraction out of "
                                                       "gt/gt.txt (0.3: MOTChallenge style; 0: every crop in "
                                                       "view). Column 9 keeps the visible fraction.")] = 0.0,
) -> None:
    """Render a top-down field sequence with ground truth (img1/, gt/gt.txt, seqinfo.ini, poses.csv, ...).

    Example: rowsight simulate topdown --scenario back-and-forth --seed 3 --look random --look-seed 12
    --min-visibility 0.3 --out runs/bf3-look12
    """
    from rowsight.apps.simulate import simulate_topdown_sequence
    from rowsight.core.errors import InputError

    if look not in ("default", "random"):
        raise InputError("--look", "default or random", repr(look))
    if look == "random" and look_seed is None:
        look_seed = seed
    with progress_bar("simulating") as progress:
        summary = simulate_topdown_sequence(out, scenario=scenario, seed=seed, frames=frames, crop=crop,
                                            config_path=config, progress=progress, look_seed=look_seed,
                                            min_visibility=min_visibility)
    _echo(summary)


@simulate_app.command("weeding")
def simulate_weeding(
    out: Annotated[Path, typer.Option("--out", help="Output scene folder (scene.json, top/, gt/, world.npz).")],
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives byte-identical files.")] = 0,
    config: Annotated[Path | None, typer.Option(help="YAML file with WeedingSceneConfig keys.")] = None,
) -> None:
    """Render an RGB-D weeding scene for the XYZ gantry (top camera, wrist camera world, ground truth).

    Example: rowsight simulate weeding --seed 3 --out runs/weeding3
    """
    from rowsight.apps.simulate import simulate_weeding_scene

    _echo(simulate_weeding_scene(out, seed=seed, config_path=config))


@simulate_app.command("strips")
def simulate_strips(
    out: Annotated[Path, typer.Option("--out", help="Output scene folder (scene.json, calib.yaml, rgb/, nir/, red/, "
                                                    "depth/, ms_map/, gt/).")],
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives byte-identical files.")] = 0,
    frames: Annotated[int | None, typer.Option(help="Stops to render (default 12).")] = None,
    no_depth: Annotated[bool, typer.Option("--no-depth", help="Leave the depth images out.")] = False,
    config: Annotated[Path | None, typer.Option(help="YAML file with StripsSceneConfig keys.")] = None,
) -> None:
    """Render a strip-cropping scene (green and red cabbage, tilted camera, NIR and red bands, NDVI map, ground truth).

    Example: rowsight simulate strips --seed 3 --frames 12 --out runs/strips3
    """
    from rowsight.apps.simulate import simulate_strips_scene

    with progress_bar("simulating") as progress:
        summary = simulate_strips_scene(out, seed=seed, frames=frames, depth=not no_depth, config_path=config,
                                        progress=progress)
    _echo(summary)


#: Command-line flags of detector options (for one-line refusals naming the flag).
DETECTOR_FLAGS = {"model": "--model", "names": "--names", "crop": "--crop", "threads": "--threads",
                  "return_masks": "--masks", "crop_classifier": "--crop-classifier", "row_prior": "--row-prior"}


@app.command("detect")
def detect(
    source: Annotated[Path, typer.Argument(help="Video file, image folder, MOTChallenge sequence folder "
                                                f"{BAG_SOURCE_HELP}.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    topic: TopicOption = None,
    depth_topic: DepthTopicOption = None,
    odometry_topic: OdometryTopicOption = None,
    detector: Annotated[str, typer.Option(help="Detector: vegetation (default), crops (vegetation + crop size "
                                               "prior) or onnx (a YOLO model, --model).")] = "vegetation",
    model: Annotated[Path | None, typer.Option(help="YOLO ONNX model (v5/v8/11, detection or segmentation) for "
                                                    "--detector onnx (default: the shipped model).")] = None,
    names: Annotated[Path | None, typer.Option(help="Class names of the model (one per line, or a YAML/JSON list "
                                                    "or data.yaml), overriding its metadata.")] = None,
    crop: Annotated[str | None, typer.Option(help="The crop's class name in the model: plants become crop "
                                                  "(class 0) or weed (class 1, every other class); with --masks "
                                                  "also writes classes/<image stem>.png.")] = None,
    masks: Annotated[bool, typer.Option("--masks", help="Write masks/<image stem>.png (255 = vegetation) and ask the "
                                                        "detector for instance masks.")] = False,
    overlay: Annotated[bool, typer.Option("--overlay", help="Write overlay.mp4 with the detections.")] = False,
    config: Annotated[Path | None, typer.Option(help="YAML with the detector's keys (the layout of "
                                                     "configs/default.yaml, or a bare mapping).")] = None,
    threads: Annotated[int | None, typer.Option(help="Inference threads of the onnx detector (default 1).")] = None,
    crop_classifier: Annotated[str | None, typer.Option(help="With --crop, who decides crop or weed: auto (the "
                                                             "shipped classifier when trained for this crop, else "
                                                             "the model's classes), none (the model's classes) or "
                                                             "a classifier .onnx (rowsight train crop-classifier)."
                                                        )] = None,
    row_prior: Annotated[bool, typer.Option("--row-prior", help="With --crop: the crop row fitted to each frame's "
                                                                "plants vetoes crops off it and rescues weeds "
                                                                "in its gaps.")] = False,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Detect plants; write det.txt (MOTChallenge), detections.json (COCO), optional masks, classes and overlay.

    Example: rowsight detect IMAGES --out out --detector onnx --model yolov8n-seg.onnx --crop carrot --masks
    """
    from rowsight.apps.common import build_detector, check_detector_name, detector_fields
    from rowsight.apps.detect import run_detect

    check_detector_name(detector)
    given = {"model": model, "names": names, "crop": crop, "threads": threads, "crop_classifier": crop_classifier,
             "row_prior": row_prior or None}
    options = {k: str(v) if isinstance(v, Path) else v for k, v in given.items() if v is not None}
    if masks and "return_masks" in detector_fields(detector):
        options["return_masks"] = True
    det = build_detector(detector, None, config, options=options, flags=DETECTOR_FLAGS)
    with (open_sinks(out_bag, live, _echo, source, bag_topics(topic, depth_topic, odometry_topic)) as sinks,
          progress_bar("detecting") as progress):
        res = run_detect(source, out, detector=det, write_masks=masks, overlay=overlay, progress=progress,
                         class_maps=crop is not None and masks, on_frame=sinks or None,
                         topics=bag_topics(topic, depth_topic, odometry_topic))
    skipped = ", ".join(f"{k}: {v}" for k, v in res.skipped.items() if v)
    _echo(f"{res.frames} frames, {res.detections} detections → {res.det_path}, {res.coco_path}"
          + (f" (skipped {skipped})" if skipped else ""))


@app.command("track")
def track(
    source: Annotated[Path, typer.Argument(help="MOTChallenge sequence folder, video, image folder, a folder "
                                                f"without images when --detections is given, {BAG_SOURCE_HELP}.")],
    out: Annotated[Path, typer.Option("--out", help="Output tracker file (MOTChallenge).")],
    topic: TopicOption = None,
    depth_topic: DepthTopicOption = None,
    odometry_topic: OdometryTopicOption = None,
    tracker: Annotated[str, typer.Option(help="Tracker: fieldmap (default), lettucetrack or sort.")] = "fieldmap",
    detections: Annotated[Path | None, typer.Option(help="MOTChallenge detection file (else det/det.txt, "
                                                          "else --detector on the images).")] = None,
    odometry: Annotated[Path | None, typer.Option(help="Wheel odometry CSV (frame,t_s,x_odom_m,y_odom_m,"
                                                       "yaw_odom_rad).")] = None,
    camera: Annotated[Path | None, typer.Option(help="Calibration YAML (OpenCV or ROS) with T_robot_camera.")] = None,
    no_images: Annotated[bool, typer.Option("--no-images", help="Ignore images: track on detections alone.")] = False,
    detector: Annotated[str, typer.Option(help="Detector when there is no detection file: crops (vegetation "
                                               "+ crop size prior, default), vegetation (every plant) or onnx "
                                               "(a YOLO model, --model).")] = "crops",
    model: Annotated[Path | None, typer.Option(help="YOLO ONNX model for --detector onnx (default: the shipped "
                                                    "model).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML in the layout of configs/default.yaml (tracker and "
                                                     "detector keys to change).")] = None,
    assume_camera: Annotated[str | None, typer.Option(help="HEIGHT_M,FOCAL_PX of a downward camera to assume "
                                                           "when there is no calibration (else the reference "
                                                           "rig is assumed, with a warning).")] = None,
    out_bag: OutBag = None,
    live: Live = None,
) -> None:
    """Give every plant one id; write frame,id,left,top,width,height,score,-1,visibility,-1 rows."""
    from rowsight.apps.common import check_detector_name, detector_choice
    from rowsight.apps.track import run_track

    check_detector_name(detector)
    det = detector_choice(detector, config, {"model": str(model)} if model is not None else {}, DETECTOR_FLAGS)
    with (open_sinks(out_bag, live, _echo, source, bag_topics(topic, depth_topic, odometry_topic)) as sinks,
          progress_bar("tracking") as progress):
        res = run_track(source, out, tracker=tracker, detections=detections, odometry=odometry, camera=camera,
                        use_images=not no_images, detector=det, progress=progress, config=config,
                        assume_camera=assume_camera, warn=_warn, on_frame=sinks or None,
                        topics=bag_topics(topic, depth_topic, odometry_topic))
    mode = "images + detections" if res.used_images else "detections only"
    _echo(f"{res.frames} frames ({mode}), {res.ids} plant ids, {res.rows} rows → {res.out_path}")


@eval_app.command("mot")
def eval_mot(
    ctx: typer.Context,
    gt: Annotated[Path, typer.Option("--gt", help="MOTChallenge sequence folder (or a folder of them).")],
    tracks: Annotated[Path, typer.Option("--tracks", help="Tracker file, or a folder of <seq>.txt.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write all metrics as JSON.")] = None,
    backend: Annotated[str, typer.Option(help="Metrics library: motrics (default, installed with rowsight) or "
                                              "trackeval (the reference, if installed); same numbers.")] = "motrics",
    report: ReportOption = None,
) -> None:
    """HOTA, DetA, AssA, MOTA, IDF1, IDSW (TrackEval's metrics) and spray-once counts per ground-truth plant."""
    from rowsight.apps.common import write_json
    from rowsight.eval.mot import evaluate_mot_paths

    results = evaluate_mot_paths(gt, tracks, backend=backend)
    header = f"{'sequence':<16}{'HOTA':>7}{'DetA':>7}{'AssA':>7}{'MOTA':>7}{'IDF1':>7}{'IDSW':>6}" \
             f"{'plants':>8}{'once':>6}{'twice+':>8}{'missed':>8}{'merged':>8}"
    _echo(header)
    for name, m in results.items():
        s = m.spray
        _echo(f"{name:<16}{m.hota:7.1f}{m.deta:7.1f}{m.assa:7.1f}{m.mota:7.1f}{m.idf1:7.1f}{m.idsw:6d}"
              f"{s.plants:8d}{s.sprayed_once:6d}{s.sprayed_multiple:8d}{s.missed:8d}{s.merged_ids:8d}")
    if json_out is not None:
        write_json(json_out, {k: v.as_dict() for k, v in results.items()})
    if report is not None:
        from rowsight.apps.eval_reports import write_mot_report

        write_mot_report(report, results, gt=gt, tracks=tracks, command=command_line(ctx))


@app.command("spray")
def spray(
    source: Annotated[Path, typer.Argument(help="MOTChallenge sequence folder, video, image folder "
                                                f"{BAG_SOURCE_HELP}.")],
    ledger: Annotated[str, typer.Option("--ledger", help="sqlite:///path.db or postgresql://user@host/db")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (valve_events.csv, nozzles.yaml).")],
    topic: TopicOption = None,
    depth_topic: DepthTopicOption = None,
    odometry_topic: OdometryTopicOption = None,
    tracker: Annotated[str, typer.Option(help="Tracker (must support resuming): fieldmap.")] = "fieldmap",
    nozzles: Annotated[Path | None, typer.Option(help="Boom YAML (default: configs/nozzles.yaml).")] = None,
    run: Annotated[str | None, typer.Option("--run", help="Run name in the ledger; the same name resumes it "
                                                           "(default: the source folder's name).")] = None,
    field: Annotated[str, typer.Option(help="Field name: each plant is treated at most once per field.")] = "default",
    detections: Annotated[Path | None, typer.Option(help="MOTChallenge detections instead of the detector.")] = None,
    odometry: Annotated[Path | None, typer.Option(help="Wheel odometry CSV.")] = None,
    camera: Annotated[Path | None, typer.Option(help="Calibration YAML with T_robot_camera.")] = None,
    no_images: Annotated[bool, typer.Option("--no-images", help="Track on detections alone.")] = False,
    driver: Annotated[str, typer.Option(help="Valve driver: simulated, gpio or serial.")] = "simulated",
    port: Annotated[str | None, typer.Option(help="Serial port of the serial driver (/dev/ttyUSB0, COM3, "
                                                  "socket://host:port).")] = None,
    driver_option: Annotated[list[str] | None, typer.Option("--driver-option", help="KEY=VALUE driver setting "
                                                            "(repeatable), e.g. baudrate=19200, "
                                                            "expect_echo=false, pins=[17,27].")] = None,
    assume_camera: Annotated[str | None, typer.Option(help="HEIGHT_M,FOCAL_PX of a downward camera, when the "
                                                           "sequence has no calibration: without a calibration "
                                                           "or this, spray refuses to run.")] = None,
    detector: Annotated[str | None, typer.Option(help="Detector when there is no detection file "
                                                      "(default: crops; onnx: a YOLO model, --model).")] = None,
    model: Annotated[Path | None, typer.Option(help="YOLO ONNX model for --detector onnx (default: the shipped "
                                                    "model).")] = None,
    config: Annotated[Path | None, typer.Option(help="YAML in the layout of configs/default.yaml (tracker and "
                                                     "detector keys to change).")] = None,
    commit_frames: Annotated[int, typer.Option(help="At most this many frames per ledger commit (a valve "
                                                    "command always commits first; 1: every frame).")] = 30,
    out_bag: OutBag = None,
    live: Live = None,
    console_port: ConsoleOption = None,
) -> None:
    """Treat every plant exactly once; record into the ledger; resume after a crash with the same command."""
    from rowsight.act.session import CommitGrouping
    from rowsight.apps.common import check_detector_name, detector_choice
    from rowsight.apps.spray import driver_options, run_spray

    check_detector_name(detector)
    det = detector_choice(detector, config, {"model": str(model)} if model is not None else {}, DETECTOR_FLAGS)
    opts = driver_options(driver, driver_option or [], port)
    grouping = CommitGrouping(max_frames=commit_frames)
    with (open_sinks(out_bag, live, _echo, source, bag_topics(topic, depth_topic, odometry_topic)) as sinks,
          attached_console(console_port, ledger, field, nozzles, _echo) as attached,
          progress_bar("spraying") as progress):
        on_frame = chain_sinks(spray_sink(sinks, nozzles), attached.on_frame if attached is not None else None)
        res = run_spray(source, ledger, out, tracker=tracker, nozzles=nozzles, run_name=run, field_name=field,
                        detections=detections, odometry=odometry, camera=camera, use_images=not no_images,
                        driver=driver, driver_options=opts, progress=progress, assume_camera=assume_camera,
                        detector=det, config=config, grouping=grouping, warn=_warn,
                        on_frame=on_frame, topics=bag_topics(topic, depth_topic, odometry_topic))
    _echo(res.summary())


@ledger_app.command("export")
def ledger_export(
    ledger: Annotated[str, typer.Option("--ledger", help="Ledger URL.")],
    out: Annotated[Path, typer.Option("--out", help="Output file.")],
    fmt: Annotated[str, typer.Option("--format", help="csv or geojson.")] = "csv",
    field: Annotated[str | None, typer.Option(help="Only this field.")] = None,
) -> None:
    """One row per treatment: plant_id,kind,t_s,frame,x_field_m,y_field_m,… (opens the ledger read-only;
    ledger problems such as a damaged checkpoint are warnings, the intact treatments are exported)."""
    from rowsight.act.ledger import export_report, open_ledger
    from rowsight.core.errors import InputError

    if fmt not in ("csv", "geojson"):
        raise InputError("--format", "csv or geojson", repr(fmt))
    with open_ledger(ledger, read_only=True) as led:
        res = export_report(led, out, fmt=fmt, field=field)
    for w in res.warnings:
        sys.stderr.write(f"warning: {' '.join(w.split())}\n")
    tail = f" ({len(res.warnings)} ledger problem(s) above: rowsight ledger check)" if res.warnings else ""
    _echo(f"{res.treatments} treatments → {res.path}{tail}")


@ledger_app.command("check")
def ledger_check(ledger: Annotated[str, typer.Option("--ledger", help="Ledger URL.")]) -> None:
    """Run the ledger's consistency check (read-only); exit 1 when it finds a problem."""
    from rowsight.act.ledger import open_ledger

    with open_ledger(ledger, read_only=True) as led:
        rep = led.check()
    for p in rep.problems:
        _echo(f"problem: {p}")
    _echo(("ok: " if rep.ok else "FAILED: ") + ", ".join(f"{k} {v}" for k, v in rep.counts.items()))
    if not rep.ok:
        raise typer.Exit(1)


@ledger_app.command("migrate")
def ledger_migrate(ledger: Annotated[str, typer.Option("--ledger", help="Ledger URL.")]) -> None:
    """Upgrade a ledger of an older schema version in place (one transaction); a current one is left as is.
    Exit 1 when the upgraded ledger's check finds a problem."""
    from rowsight.act.ledger import SCHEMA_VERSION, open_ledger
    from rowsight.act.ledger.sqlite import path_from_url
    from rowsight.core.errors import InputError

    if ledger.lower().startswith("sqlite:") and not path_from_url(ledger).exists():
        raise InputError(path_from_url(ledger), "an existing ledger file to migrate", "no such file")
    with open_ledger(ledger) as led:
        before = getattr(led, "opened_schema_version", SCHEMA_VERSION)
        rep = led.check()
    if before == SCHEMA_VERSION:
        _echo(f"schema version {SCHEMA_VERSION}: nothing to migrate")
    else:
        _echo(f"migrated schema version {before} → {SCHEMA_VERSION}: " + ("ok" if rep.ok else "check FAILED"))
    for p in rep.problems:
        _echo(f"problem: {p}")
    if not rep.ok:
        raise typer.Exit(1)


@eval_app.command("spray")
def eval_spray(
    ctx: typer.Context,
    gt: Annotated[Path, typer.Option("--gt", help="Simulated sequence folder (poses.csv, plants.csv).")],
    events: Annotated[Path, typer.Option("--events", help="valve_events.csv (nozzles.yaml beside it).")],
    nozzles: Annotated[Path | None, typer.Option(help="Boom YAML (default: nozzles.yaml beside the events).")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the evaluation as JSON.")] = None,
    valve_times: Annotated[str, typer.Option(help="auto: the valves' actual switching times (valve_actual.csv "
                                                  "beside the events) when present, else the planner's; "
                                                  "actual; intended.")] = "auto",
    report: ReportOption = None,
) -> None:
    """Per plant: sprayed area fraction and sprays; double sprays, sprays on bare soil, chemical use."""
    from rowsight.apps.common import write_json
    from rowsight.apps.spray import evaluate_spray_run

    ev = evaluate_spray_run(gt, events, nozzles, valve_times=valve_times)
    _echo("valve times: " + ("actual (valve_actual.csv: when the valves really switched)" if ev.valve_times == "actual"
                             else "intended (the planner's ground times in valve_events.csv)"))
    _echo(f"crops {ev.crops}, eligible (passed under the boom after being seen) {ev.eligible}")
    _echo(f"coverage ≥ 95 %: {ev.covered_95} of {ev.eligible} ({100 * ev.covered_95_fraction:.1f} %), "
          f"mean coverage {100 * ev.mean_coverage:.1f} %")
    _echo(f"double-sprayed plants: {ev.double_sprayed} (sprayed in two or more passes: "
          f"{ev.sprayed_in_several_passes}); sprays missing every plant: {ev.sprays_missing} of {ev.sprays}")
    _echo(f"chemical: {ev.chemical_ml:.1f} ml, {100 * ev.chemical_vs_blanket:.1f} % of blanket spraying "
          f"({ev.blanket_ml:.1f} ml)")
    if json_out is not None:
        write_json(json_out, ev.as_dict())
    if report is not None:
        from rowsight.apps.eval_reports import write_spray_report

        write_spray_report(report, ev, gt=gt, events=events, nozzles=nozzles, command=command_line(ctx))


@app.command("demo")
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("rowsight-demo"),
    frames: Annotated[int | None, typer.Option(help="Frames to simulate (default: the full scenario).")] = None,
    seed: Annotated[int, typer.Option(help="Simulator seed.")] = 0,
    app_name: Annotated[str, typer.Option(
        "--app", help="spray (spray once on a back-and-forth run), weeding (one gantry patch: RGB-D perception, "
                      "picks, cycle) or fertilize (a strip through the tilted camera: characterisation, NDVI, "
                      "cone paths, the arm) or navigate (a simulated corridor closed loop from the front "
                      "camera: rows, odometry, obstruction, steering).")] = "spray",
) -> None:
    """Simulate a run end to end and write its video, report.html and metrics.json (--app spray, weeding,
    fertilize or navigate)."""
    from rowsight.core.errors import InputError

    if app_name == "navigate":
        from rowsight.apps.demo_navigate import run_navigate_demo

        with progress_bar("navigate demo") as progress:
            nres = run_navigate_demo(out, seed=seed, progress=progress)
        _echo(nres.summary())
        return

    if app_name == "fertilize":
        from rowsight.apps.demo_fertilize import run_fertilize_demo

        with progress_bar("fertilize demo") as progress:
            fres = run_fertilize_demo(out, seed=seed, frames=frames, progress=progress)
        _echo(fres.summary())
        return

    if app_name == "weeding":
        from rowsight.apps.demo_weeding import run_weeding_demo

        with progress_bar("weeding demo") as progress:
            wres = run_weeding_demo(out, seed=seed, progress=progress)
        _echo(wres.summary())
        return
    if app_name != "spray":
        raise InputError("--app", "spray, weeding, fertilize or navigate", repr(app_name))
    from rowsight.apps.demo import run_demo

    with progress_bar("demo") as progress:
        result = run_demo(out, frames=frames, seed=seed, progress=progress)
    _echo(result.summary())


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; user errors → one line on stderr and exit code 2."""
    from rowsight.core.errors import RowsightError

    args = expand_port_flags(sys.argv[1:] if argv is None else argv,
                             {LIVE_FLAG: LIVE_DEFAULT_PORT, CONSOLE_FLAG: CONSOLE_DEFAULT_PORT})
    debug = "--debug" in args
    try:
        app(args=args, prog_name="rowsight", standalone_mode=True)
    except RowsightError as exc:
        if debug:
            traceback.print_exc()
        sys.stderr.write(f"error: {' '.join(str(exc).split())}\n")  # one line, never wrapped
        sys.exit(2)
    except OSError as exc:
        if debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        sys.stderr.write(f"error: {where}{exc.strerror or exc}\n")
        sys.exit(2)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
