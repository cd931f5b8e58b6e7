"""Image files: decoding, natural-order listing, and the image-folder and MOTChallenge frame sources.

Images are decoded with OpenCV into ``(H, W, 3)`` uint8 BGR arrays (grey images are expanded to three
channels, 16-bit images are reduced to 8 bits by keeping the high byte, alpha is dropped). A grey image has
no colour for a vegetation index to find: :class:`rowsight.detect.vegetation.VegetationDetector` logs a
warning on the first such frame rather than returning no plants silently. Folders are listed in *natural* order
(``2.jpg`` before ``10.jpg``), which is the order frame indices follow.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.io.mot import read_seqinfo
from rowsight.io.odometry import OdometryTrack
from rowsight.io.sources import DEFAULT_FRAME_RATE_HZ, FrameSource, RawFrame

log = logging.getLogger(__name__)

#: File name extensions (lower case, with the dot) that are treated as images.
IMAGE_EXTENSIONS: tuple[str, ...] = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
_EXPECTED_IMAGES = f"image files ({', '.join(IMAGE_EXTENSIONS)})"
_DIGITS = re.compile(r"(\d+)")


def natural_sort_key(name: str) -> tuple[tuple[int, int, str], ...]:
    """Sort key that orders embedded numbers by value: ``img2.png`` < ``img10.png``.

    Text parts compare case-insensitively; names that tie (``01.jpg`` and ``1.jpg``) fall back to the
    exact name, so the order is total and stable across platforms.
    """
    parts: list[tuple[int, int, str]] = []
    for i, piece in enumerate(_DIGITS.split(name)):
        if not piece:
            continue
        parts.append((0, int(piece), "") if i % 2 else (1, 0, piece.casefold()))
    parts.append((2, 0, name))
    return tuple(parts)


def is_image_file(path: str | Path) -> bool:
    """Whether *path* has one of :data:`IMAGE_EXTENSIONS` (case-insensitive); the file is not opened."""
    return Path(path).suffix.lower() in IMAGE_EXTENSIONS


def _is_listed_image(path: Path, extensions: tuple[str, ...] = IMAGE_EXTENSIONS) -> bool:
    """An image file in a folder listing: right extension and not hidden (``._a.jpg`` is macOS metadata)."""
    return path.suffix.lower() in extensions and not path.name.startswith(".")


def _list_files(directory: Path) -> list[Path]:
    """Regular files directly inside *directory* (not recursive), natural order."""
    try:
        entries = list(os.scandir(directory))
    except FileNotFoundError:
        raise InputError(directory, "a folder of images", "no such folder") from None
    except NotADirectoryError:
        raise InputError(directory, "a folder of images", "a file") from None
    except OSError as exc:
        raise InputError(directory, "a readable folder", exc.strerror or str(exc)) from None
    files = [Path(e.path) for e in entries if e.is_file()]
    return sorted(files, key=lambda p: natural_sort_key(p.name))


def iter_image_files(directory: str | Path) -> Iterator[Path]:
    """Image files directly inside *directory*, in natural file-name order.

    Only the extension is checked (:data:`IMAGE_EXTENSIONS`, case-insensitive); sub-folders, hidden
    files (``.name``) and other files are left out. Nothing is decoded.

    Raises:
        InputError: *directory* does not exist, is not a folder or cannot be listed.
    """
    return (p for p in _list_files(Path(directory)) if _is_listed_image(p))


def as_bgr8(image: NDArray[np.generic]) -> NDArray[np.uint8]:
    """Bring a decoded image to ``(H, W, 3)`` uint8 BGR (grey → 3 channels, BGRA → BGR, 16 bit → 8 bit)."""
    img = image
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.ndim == 3 and img.shape[2] == 1:
        img = cv2.cvtColor(img[:, :, 0], cv2.COLOR_GRAY2BGR)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return np.ascontiguousarray(img)


def _decode(path: Path) -> NDArray[np.uint8] | str:
    """The decoded image, or the reason it could not be decoded (a short phrase for messages)."""
    try:
        buf = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return exc.strerror or str(exc)
    return decode_bytes(buf)


def decode_bytes(buf: NDArray[np.uint8], *, empty: str = "an empty file", what: str = "data"
                 ) -> NDArray[np.uint8] | str:
    """An encoded image's bytes (JPEG, PNG, …; ``(N,)`` uint8) → ``(H, W, 3)`` uint8 BGR, or the reason they do not
    decode (a short phrase for messages: *empty* for no bytes, else ``"undecodable <what> (N bytes)"``)."""
    if buf.size == 0:
        return empty
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        return f"undecodable {what} ({buf.size} bytes)"
    return as_bgr8(img)


def read_image(path: str | Path) -> NDArray[np.uint8]:
    """Read one image file as ``(H, W, 3)`` uint8 BGR.

    Raises:
        InputError: The file is missing, unreadable or not an image OpenCV can decode, e.g.
            ``a.jpg: expected an image file OpenCV can decode, got undecodable data (17 bytes)``.
    """
    p = Path(path)
    result = _decode(p)
    if isinstance(result, str):
        raise InputError(p, "an image file OpenCV can decode", result)
    return result


def _none_found(directory: Path, others: list[str]) -> str:
    """``"none"``, plus what the folder holds instead (other files, sub-folders) to point the user on."""
    hints = []
    if others:
        hints.append(f"{len(others)} other file(s): {_preview(others)}")
    subdirs = sorted((e.name for e in os.scandir(directory) if e.is_dir()), key=natural_sort_key)
    if subdirs:
        hints.append(f"sub-folder(s): {_preview(subdirs)}")
    return f"none ({'; '.join(hints)})" if hints else "none"


def _preview(names: Iterable[str], limit: int = 3) -> str:
    items = list(names)
    shown = ", ".join(items[:limit])
    return shown + (", …" if len(items) > limit else "")


class ImageFolderSource(FrameSource):
    """Frames from a folder of image files (or from a single image file).

    Files are taken in natural name order; ``Frame.index`` is the file's position among the folder's
    image files, so it stays aligned with the file order (and with MOTChallenge frame numbers
    ``index + 1``) even when a file is skipped. ``t_s = index / frame_rate_hz``.

    Non-image files (by extension; also hidden files such as ``._a.jpg``) are counted in
    ``stats.not_image`` with one warning when the folder is opened. Files that fail to decode are
    counted in ``stats.undecodable`` and skipped; images whose size differs from the first decoded image
    are counted in ``stats.size_mismatch`` and skipped. Sub-folders are ignored.

    Args:
        path: The folder, or one image file.
        frame_rate_hz: Frame rate used for time stamps (default 30 Hz).
        odometry: Odometry attached to frames by index.

    Raises:
        InputError: The folder holds no image files (``DIR: expected image files (.jpg, …), got none``),
            or a single image file given as *path* cannot be decoded.
    """

    kind = "images"

    def __init__(
        self,
        path: str | Path,
        *,
        frame_rate_hz: float | None = None,
        odometry: OdometryTrack | str | Path | None = None,
    ) -> None:
        p = Path(path)
        super().__init__(p, frame_rate_hz=self._check_rate(frame_rate_hz) or DEFAULT_FRAME_RATE_HZ,
                         odometry=odometry)
        if p.is_file():
            image = read_image(p)  # a single file named explicitly: failing to decode it is an error
            self._files = [p]
            self.image_size = (image.shape[1], image.shape[0])
        else:
            files = _list_files(p)
            images = [f for f in files if _is_listed_image(f)]
            others = [f.name for f in files if not _is_listed_image(f)]
            if not images:
                raise InputError(p, _EXPECTED_IMAGES, _none_found(p, others))
            self._note_not_images(others)
            self._files = images
        self._indices = list(range(len(self._files)))
        self.names = [f.name for f in self._files]
        self.num_frames = len(self._files)

    def _note_not_images(self, others: list[str]) -> None:
        self.stats.not_image = len(others)
        if others:
            log.warning("%s: skipped %d non-image file(s): %s", self.path, len(others), _preview(others))

    def _iter_raw(self, start_index: int = 0) -> Iterator[RawFrame]:
        for index, f in zip(self._indices, self._files, strict=True):
            if index < start_index:
                continue
            result = _decode(f)
            if isinstance(result, str):
                yield RawFrame(index, f.name, None, result, f)
            else:
                yield RawFrame(index, f.name, result, None, f)


class MotSequenceSource(ImageFolderSource):
    """Frames of a MOTChallenge sequence folder (``seqinfo.ini`` plus images in ``imDir``).

    Image files are those in ``imDir`` ending in ``imExt`` (case-insensitive, hidden files excluded);
    other files there count as ``not_image``. When every image is named by its frame number
    (``000001.jpg``), ``Frame.index`` is that number minus one, so a missing file does not shift later
    frames; otherwise it is the position in natural order. Time stamps use ``frameRate`` from
    ``seqinfo.ini`` unless *frame_rate_hz* is given.

    An ``odometry.csv`` in the sequence folder is **not** attached automatically; pass it as *odometry*
    (the CLI does).

    Raises:
        InputError: ``seqinfo.ini`` is missing or malformed (see :func:`rowsight.io.mot.read_seqinfo`),
            ``imDir`` does not exist, or it holds no ``imExt`` files.
    """

    kind = "mot"

    def __init__(
        self,
        path: str | Path,
        *,
        frame_rate_hz: float | None = None,
        odometry: OdometryTrack | str | Path | None = None,
    ) -> None:
        seq_dir = Path(path)
        info = read_seqinfo(seq_dir)
        rate = self._check_rate(frame_rate_hz) or info.frame_rate_hz
        FrameSource.__init__(self, seq_dir, frame_rate_hz=rate, odometry=odometry)
        self.seqinfo = info
        self.image_size = (info.width_px, info.height_px)  # until the first image is decoded
        im_dir = seq_dir / info.im_dir
        if not im_dir.is_dir():
            raise InputError(im_dir, f"the image folder named by imDir={info.im_dir} in seqinfo.ini",
                             "no such folder")
        exts = (info.im_ext.lower(),)
        files = _list_files(im_dir)
        images = [f for f in files if _is_listed_image(f, exts)]
        others = [f.name for f in files if not _is_listed_image(f, exts)]
        if not images:
            raise InputError(im_dir, f"image files ending in {info.im_ext} (imExt in seqinfo.ini)",
                             _none_found(im_dir, others))
        self._note_not_images(others)
        self._files = images
        numbers = [int(f.stem) if f.stem.isdigit() else -1 for f in images]
        named = min(numbers) >= 1 and len(set(numbers)) == len(numbers)
        self._indices = [n - 1 for n in numbers] if named else list(range(len(images)))
        self.names = [f.name for f in images]
        self.num_frames = len(images)
        if len(images) < info.seq_length:
            first = ""
            if named:
                present = set(numbers)
                missing = next(n for n in range(1, info.seq_length + 1) if n not in present)
                first = f" (first missing frame: {missing})"
            log.warning("%s: seqinfo.ini announces seqLength=%d, %s/ has %d image(s)%s",
                        seq_dir, info.seq_length, info.im_dir, len(images), first)
        elif max(self._indices) + 1 > info.seq_length:
            log.warning("%s: %s/ has frames beyond seqLength=%d (up to frame %d); they are read too",
                        seq_dir, info.im_dir, info.seq_length, max(self._indices) + 1)

    def _first_size(self, size: tuple[int, int], name: str) -> None:
        if self.seqinfo is not None and size != (self.seqinfo.width_px, self.seqinfo.height_px):
            log.warning("%s: seqinfo.ini says %dx%d px, the first image %s is %dx%d px; "
                        "using the images' size",
                        self.path, self.seqinfo.width_px, self.seqinfo.height_px, name, *size)


def read_raster(path: Path, what: str, dtype: type, channels: int, size: tuple[int, int] | None,
                size_source: str = "the camera's") -> NDArray[Any]:
    """An image read unchanged (8- or 16-bit, 1 or 3 channels) and checked: its dtype, channels and size.

    Args:
        path: The file.
        what: What it should be (for the error: ``"a uint16 depth image"``).
        dtype: Expected dtype (``np.uint8``, ``np.uint16``).
        channels: Expected channels (1 or 3; OpenCV's BGR order for 3).
        size: Expected ``(width, height)`` in pixels, or ``None`` for any.
        size_source: Where the expected size comes from (for the error).

    Raises:
        InputError: No such file, not decodable, another dtype, channel count or size (one line).
    """
    if not path.is_file():
        raise InputError(path, what, "no such file")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(path, what, "a file OpenCV cannot decode")
    ch = 1 if img.ndim == 2 else img.shape[2]
    if img.dtype != dtype or ch != channels:
        raise InputError(path, what, f"{img.dtype} with {ch} channel(s)")
    if size is not None and (img.shape[1], img.shape[0]) != size:
        raise InputError(path, f"{what} of {size_source} {size[0]}x{size[1]} px", f"{img.shape[1]}x{img.shape[0]} px")
    return img

