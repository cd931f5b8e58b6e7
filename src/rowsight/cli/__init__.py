"""The ``rowsight`` command line: parse, call an app, print. No algorithm here."""
