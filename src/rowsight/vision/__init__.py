"""rowsight.vision."""
