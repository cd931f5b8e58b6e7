"""rowsight.sim."""
