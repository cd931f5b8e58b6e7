"""rowsight.eval."""
