"""File formats and frame sources: MOTChallenge, calibration YAML, video and image folders."""
