"""clutch_cli: the `clutch` command and its sub-commands (the top layer)."""
