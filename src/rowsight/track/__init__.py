"""rowsight.track."""
