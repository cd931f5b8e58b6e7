"""rowsight.viz."""
