"""rowsight.apps."""
