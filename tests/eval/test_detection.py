import numpy as np

from rowsight.core.detections import Detections
from rowsight.eval.detection import evaluate_detections
from rowsight.io.mot import MotRecords


def gt(rows):
    a = np.asarray(rows, dtype=float)
    return MotRecords(a[:, 0], a[:, 1], a[:, 2:6], np.ones(len(a)), np.ones(len(a)), a[:, 6])


def test_precision_recall_counts():
    g = gt([[1, 1, 0, 0, 10, 10, 1.0], [1, 2, 50, 50, 60, 60, 1.0], [2, 1, 0, 0, 10, 10, 1.0]])
    det = {
        1: Detections([[0, 0, 10, 10], [100, 100, 110, 110]]),  # 1 TP, 1 FP, 1 FN
        2: Detections([[1, 0, 11, 10]]),  # TP
    }
    m = evaluate_detections(g, det)
    assert (m.tp, m.fp, m.fn) == (2, 1, 1)
    assert m.precision == 2 / 3 and m.recall == 2 / 3


def test_low_visibility_gt_is_ignored_both_ways():
    g = gt([[1, 1, 0, 0, 10, 10, 0.1], [1, 2, 50, 50, 60, 60, 0.1]])
    det = {1: Detections([[0, 0, 10, 10]])}
    m = evaluate_detections(g, det, min_visibility=0.5)
    assert (m.tp, m.fp, m.fn) == (0, 0, 0)
