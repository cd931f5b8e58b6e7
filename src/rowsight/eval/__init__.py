"""Metrics: detection, segmentation, MOT and spray-once, treatment KPIs."""
