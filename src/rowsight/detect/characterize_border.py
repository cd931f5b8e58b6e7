"""Which plants the image border cuts, and the thin appendages that join a whole plant to a cut one.

A plant whose pixels reach the image border is left out (its radius and centre would be those of the part in
view). A whole plant can still reach the border through somebody else's pixels: the tip of a neighbour's leaf,
cut by the border, that touches it and is too thin to be a plant of its own (the top-view split needs a seed
as deep as ``min_crop_radius_m / 2``). Dropping the joined instance loses the whole plant.
:func:`trim_border_appendages` cuts such appendages: a label that reaches the border is opened with a disc
(``open_px`` working pixels: the core opening of :mod:`rowsight.vision.topview`); a connected part of what the
opening removes (leaf tips, bridges, slivers) that reaches the image's edge is an appendage. When the body
alone no longer reaches the border and the appendages are a small share of the label (``max_share``), they are
unlabelled and the plant is whole; otherwise the label is left as it was (cut). The appendage may have been the
plant's own leaf tip running past the edge (on simulator tuning seeds 100–111: 4 of ~1,600 plant views that the
truth counts as cut were reported, one with its radius 10 % short, while 2 whole plants were found): the
characterizer widens a trimmed plant's radius 1-sigma (``TRIMMED_RADIUS_SD``) so a map merging its views
trusts the others more.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

#: Added to a trimmed plant's radius 1-sigma, as a share of its radius (in quadrature).
TRIMMED_RADIUS_SD = 0.05


def touches_border_full(labels: NDArray[np.integer], mask: NDArray[np.bool_], n: int, band_px: int
                        ) -> NDArray[np.bool_]:
    """``(n,)`` whether each working label, carried up to full resolution (nearest, as ``cv2.resize``) and kept
    on the full-resolution *mask*, has a pixel in the image's outer *band_px* full pixels."""
    H, W = mask.shape
    hh, ww = labels.shape
    rows = np.r_[np.arange(band_px), np.arange(H - band_px, H)]
    cols = np.r_[np.arange(band_px), np.arange(W - band_px, W)]
    r_of, c_of = (np.arange(H) * hh) // H, (np.arange(W) * ww) // W  # the working pixel nearest-upsampling takes
    lab = np.asarray(labels)
    edge = np.concatenate([lab[r_of[rows]][:, c_of][mask[rows]], lab[r_of][:, c_of[cols]][mask[:, cols]]])
    hit = np.zeros(n + 1, bool)
    hit[edge] = True
    return hit[1:]


def trim_border_appendages(labels: NDArray[np.integer], n: int, border: NDArray[np.bool_],
                           mask: NDArray[np.bool_], band_px: int, open_px: int, max_share: float = 0.25
                           ) -> tuple[NDArray[np.integer], NDArray[np.bool_]]:
    """Labels with the border-reaching appendages of whole plants cut (module docstring), and the new flags.

    Args:
        labels: ``(h, w)`` working-resolution labels ``0..n`` (not modified).
        n: Number of labels.
        border: ``(n,)`` whether each label reaches the border (:func:`touches_border_full`).
        mask: ``(H, W)`` full-resolution vegetation mask.
        band_px: Border band of :func:`touches_border_full`, full pixels.
        open_px: Radius of the opening disc, working pixels (< 1: nothing is trimmed). Raising it cuts thicker
            appendages (and risks taking a cut plant's narrow visible part for one: it then stays cut unless
            the part is under *max_share* of the label).
        max_share: Largest share of a label's pixels an appendage may hold.

    Returns:
        ``(labels, border)``: a new label image where a trim was made (else *labels* itself) and ``(n,)`` flags.
    """
    cand = np.flatnonzero(border) + 1
    if open_px < 1 or len(cand) == 0:
        return labels, border
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * open_px + 1, 2 * open_px + 1))
    h, w = labels.shape
    boxes = ndimage.find_objects(labels, max_label=n)
    out = np.array(labels, copy=True)
    trimmed: list[tuple[tuple[slice, slice], NDArray[np.bool_], int]] = []
    for lab in cand.tolist():
        box = boxes[lab - 1]
        if box is None:
            continue
        sl = (slice(max(box[0].start - open_px, 0), min(box[0].stop + open_px, h)),
              slice(max(box[1].start - open_px, 0), min(box[1].stop + open_px, w)))
        m = out[sl] == lab
        # beyond the image is soil here (OpenCV's default border would keep a sliver along the edge)
        core = cv2.erode(m.view(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        edges = [e for e, at in (((0, slice(None)), sl[0].start == 0), ((-1, slice(None)), sl[0].stop == h),
                                 ((slice(None), 0), sl[1].start == 0), ((slice(None), -1), sl[1].stop == w)) if at]
        opened = cv2.dilate(core, k)
        if not core.any() or any(opened[e].any() for e in edges):
            continue  # nothing thick, or the body itself runs to the edge: cut
        thin = (m & (opened == 0)).view(np.uint8)  # what the opening removes: leaf tips, bridges, slivers
        count, parts = cv2.connectedComponents(thin, connectivity=8)
        if count <= 1:
            continue
        lut = np.zeros(count, bool)  # the parts that reach the image's edge are the appendages
        for e in edges:
            lut[parts[e]] = True
        lut[0] = False
        cut = lut[parts]
        if cut.any() and cut.sum() <= max_share * m.sum():
            out[sl][cut] = 0
            trimmed.append((sl, cut, lab))
    if not trimmed:
        return labels, border
    now = touches_border_full(out, mask, n, band_px)
    for sl, cut, lab in trimmed:
        if now[lab - 1]:  # the body reaches the border itself: a cut plant, left as it was
            out[sl][cut] = lab
    return out, border & now
