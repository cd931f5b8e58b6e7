"""rowsight.cli."""
