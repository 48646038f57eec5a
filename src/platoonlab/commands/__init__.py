"""One module per ``platoonlab`` subcommand (see :data:`platoonlab.cli.COMMANDS`)."""
