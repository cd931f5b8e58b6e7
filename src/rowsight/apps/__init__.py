"""Application pipelines: each owns a loop over frames and hands results to sinks."""
