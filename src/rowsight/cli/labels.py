"""``rowsight labels``: convert labels between COCO, YOLO and MOTChallenge files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

labels_app = typer.Typer(help="Convert labels between COCO, YOLO and MOTChallenge files.", no_args_is_help=True)


@labels_app.command("convert")
def convert(
    src: Annotated[Path, typer.Argument(help="A COCO .json (rowsight detect's detections.json), a YOLO dataset "
                                             "folder (images/, labels/, data.yaml or classes.txt) or a "
                                             "MOTChallenge .txt (det.txt, gt.txt, tracker output).")],
    from_format: Annotated[str, typer.Option("--from", help="coco, yolo or mot.")],
    to_format: Annotated[str, typer.Option("--to", help="coco (OUT a .json) or yolo (OUT a dataset folder).")],
    out: Annotated[Path, typer.Option("--out", help="The .json file or dataset folder to write.")],
    images: Annotated[Path | None, typer.Option(help="The images: copied into OUT/images for --to yolo; for --from "
                                                     "mot the frames in order (else the sequence's seqinfo.ini).")
                      ] = None,
    names: Annotated[Path | None, typer.Option(help="Class names of a MOT file (one per line, or a data.yaml).")
                     ] = None,
    link: Annotated[bool, typer.Option("--link", help="Symlink the images instead of copying them.")] = False,
    min_score: Annotated[float, typer.Option(help="Leave out objects scored below this (detections exported for "
                                                  "a labelling tool).")] = 0.0,
) -> None:
    """Convert labels: COCO ↔ YOLO (boxes and segmentation polygons), MOTChallenge → COCO or YOLO.

    Example: rowsight labels convert out/detections.json --from coco --to yolo --images IMAGES --out dataset
    """
    from rowsight.io.labels import convert_labels
    from rowsight.io.yolo import read_class_names

    class_names = read_class_names(names) if names is not None else None
    res = convert_labels(src, from_format, to_format, out, images=images, names=class_names, link=link,
                         min_score=min_score)
    typer.echo(res.summary())
