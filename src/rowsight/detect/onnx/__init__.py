"""YOLO models through ONNX Runtime: the ``"onnx"`` detector (:class:`OnnxDetector`).

``letterbox`` (input preparation and its inverse), ``layouts`` (raw outputs → candidates, NMS, masks),
``model`` (session, input size, layout, class names) and ``detector``. ``onnxruntime`` is imported only when a
model is loaded.
"""

from rowsight.detect.onnx.detector import CROP_WEED_NAMES, OnnxDetector, OnnxDetectorConfig, shipped_model

__all__ = ["CROP_WEED_NAMES", "OnnxDetector", "OnnxDetectorConfig", "shipped_model"]
