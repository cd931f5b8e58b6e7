"""Reading ROS bags as frame sources, against decoding the same frames alone, and tracking from a bag vs a folder.

For each look (seed) a top-down sequence is simulated and its JPEG frames are written into a ROS 2 MCAP bag as
``sensor_msgs/msg/CompressedImage`` (the bytes as they are) and into a ROS 2 sqlite3 bag as raw ``bgr8``
``sensor_msgs/msg/Image``. Timed, each on the same frames in the same process:

* the floor: ``cv2.imdecode`` of the JPEG bytes already in memory (decoding alone);
* the folder: ``open_source(folder)`` (reading and decoding the files);
* the MCAP bag and the sqlite3 bag: ``open_source(bag)`` (reading, deserialising, decoding);
* ``rowsight track`` on the folder and on the MCAP bag (the same tracker file is checked), and on the folder
  with ``--out-bag`` (the cost of writing the results as a bag: a JPEG of each frame, detections, tracks,
  annotations, the field map).

The sequences run at the simulator's 30 Hz; the bag is stamped ``t0 + round(i · 1e9 / rate)`` ns, and a folder's
frames are timed in whole nanoseconds the same way, so folder and bag give the same tracker file. Speeds are
frames per second, best of ``--repeats`` passes, and the ratio to the floor.

    python bench/bag_io.py --seeds 0-2 --frames 300 --json bench/results/bag_io.json --markdown bench/results/bag_io.md
"""

from __future__ import annotations

import argparse
import filecmp
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit, seeds_arg

RATE_HZ = 30.0
TOPIC = "/camera/image_raw"
T0_NS = 1_700_000_000_000_000_000


def write_bags(seq: Path, out: Path) -> tuple[Path, Path]:
    """The sequence's frames as an MCAP bag of CompressedImage and a sqlite3 bag of raw bgr8 Image."""
    from rowsight.io.bags.results import header
    from rowsight.io.bags.types import typestore
    from rowsight.io.bags.writer import BagWriter
    from rowsight.io.images import iter_image_files

    ts = typestore()
    files = list(iter_image_files(seq / "img1"))
    mcap, sqlite = out / "frames.mcap", out / "frames_sqlite"
    with BagWriter(mcap) as w:
        w.add_topic(TOPIC + "/compressed", "sensor_msgs/msg/CompressedImage")
        for i, f in enumerate(files):
            t_ns = T0_NS + round(i * 1e9 / RATE_HZ)
            msg = ts.types["sensor_msgs/msg/CompressedImage"](header=header(t_ns, "camera_optical_frame"),
                                                              format="jpeg",
                                                              data=np.frombuffer(f.read_bytes(), np.uint8).copy())
            w.write(TOPIC + "/compressed", t_ns, msg)
    with BagWriter(sqlite) as w:
        w.add_topic(TOPIC, "sensor_msgs/msg/Image")
        for i, f in enumerate(files):
            t_ns = T0_NS + round(i * 1e9 / RATE_HZ)
            img = cv2.imread(str(f))
            h, wd = img.shape[:2]
            msg = ts.types["sensor_msgs/msg/Image"](header=header(t_ns, "camera_optical_frame"), height=h, width=wd,
                                                    encoding="bgr8", is_bigendian=0, step=3 * wd,
                                                    data=img.reshape(-1).copy())
            w.write(TOPIC, t_ns, msg)
    return mcap, sqlite


def best_fps(fn: Any, frames: int, repeats: int) -> float:
    """Frames per second of the fastest of *repeats* calls of *fn* (each handles *frames* frames)."""
    best = min(_timed(fn) for _ in range(repeats))
    return frames / best


def _timed(fn: Any) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def decode_all(blobs: list[np.ndarray]) -> None:
    """Decode every JPEG, keeping none (as a source hands each frame on and lets it go)."""
    for b in blobs:
        cv2.imdecode(b, cv2.IMREAD_COLOR)


def iterate(path: Path, topic: str | None) -> int:
    from rowsight.io.sources import open_source

    with open_source(path, topic=topic) as src:
        return sum(1 for _ in src)


def track(source: Path, out: Path, *extra: str) -> None:
    from rowsight.cli.main import main

    try:
        main(["track", str(source), "--out", str(out), *extra])
    except SystemExit as exc:
        if exc.code:
            raise RuntimeError(f"rowsight track {source} failed ({exc.code})") from None


def one_look(seed: int, frames: int, repeats: int, tmp: Path) -> dict[str, Any]:
    from rowsight.io.images import iter_image_files
    from rowsight.sim.topdown import TopDownSimulator, write_sequence

    seq = tmp / f"seq{seed}"
    write_sequence(TopDownSimulator(frame_rate_hz=RATE_HZ).run("back-and-forth", seed=seed, frames=frames), seq)
    mcap, sqlite = write_bags(seq, tmp / f"bags{seed}")
    blobs = [np.frombuffer(f.read_bytes(), np.uint8) for f in iter_image_files(seq / "img1")]
    n = len(blobs)
    h, w = cv2.imdecode(blobs[0], cv2.IMREAD_COLOR).shape[:2]
    row: dict[str, Any] = {"seed": seed, "frames": n, "size": f"{w}x{h}"}
    row["decode_fps"] = best_fps(lambda: decode_all(blobs), n, repeats)
    row["folder_fps"] = best_fps(lambda: iterate(seq, None), n, repeats)
    row["mcap_fps"] = best_fps(lambda: iterate(mcap, TOPIC + "/compressed"), n, repeats)
    row["sqlite3_raw_fps"] = best_fps(lambda: iterate(sqlite, TOPIC), n, repeats)
    assert iterate(mcap, TOPIC + "/compressed") == n == iterate(sqlite, TOPIC)
    cam = ["--camera", str(seq / "calib.yaml")]
    row["track_folder_fps"] = best_fps(lambda: track(seq, tmp / "f.txt", *cam), n, repeats)
    row["track_mcap_fps"] = best_fps(lambda: track(mcap, tmp / "b.txt", *cam), n, repeats)
    row["track_identical"] = filecmp.cmp(tmp / "f.txt", tmp / "b.txt", shallow=False)
    bags = iter(tmp / f"results{seed}_{k}.mcap" for k in range(repeats))  # a new bag each pass
    row["track_out_bag_fps"] = best_fps(lambda: track(seq, tmp / "o.txt", *cam, "--out-bag", str(next(bags))), n,
                                        repeats)
    return row


def table(rows: list[dict[str, Any]]) -> str:
    lines = ["| seed | frames | size | decode alone | folder | MCAP (JPEG) | sqlite3 (raw bgr8) | track: folder | "
             "track: MCAP | identical | track + --out-bag |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["decode_fps"]
        lines.append(
            f"| {r['seed']} | {r['frames']} | {r['size']} | {d:.0f} fps | {r['folder_fps']:.0f} fps "
            f"({r['folder_fps'] / d:.2f}×) | {r['mcap_fps']:.0f} fps ({r['mcap_fps'] / d:.2f}×) | "
            f"{r['sqlite3_raw_fps']:.0f} fps ({r['sqlite3_raw_fps'] / d:.2f}×) | {r['track_folder_fps']:.1f} fps | "
            f"{r['track_mcap_fps']:.1f} fps ({r['track_mcap_fps'] / r['track_folder_fps']:.2f}×) | "
            f"{'yes' if r['track_identical'] else '**no**'} | {r['track_out_bag_fps']:.1f} fps "
            f"({r['track_out_bag_fps'] / r['track_folder_fps']:.2f}×) |")
    mcap = [r["mcap_fps"] / r["decode_fps"] for r in rows]
    trk = [r["track_mcap_fps"] / r["track_folder_fps"] for r in rows]
    outb = [r["track_out_bag_fps"] / r["track_folder_fps"] for r in rows]
    lines.append("")
    lines.append(f"MCAP source against decoding alone: worst {min(mcap):.2f}×, median {statistics.median(mcap):.2f}×; "
                 f"tracking from the MCAP bag against the folder: worst {min(trk):.2f}×; with `--out-bag`: worst "
                 f"{min(outb):.2f}× (ratios of frames per second: 1 is as fast).")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=[0, 1, 2])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        rows = [one_look(s, a.frames, a.repeats, Path(d)) for s in a.seeds]
    emit(table(rows), a.markdown, a.json, rows)


if __name__ == "__main__":
    main()
