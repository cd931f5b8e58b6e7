"""rowsight.nav."""
