"""rowsight.act."""
