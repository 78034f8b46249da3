"""``rigctl``: the command-line front end (rig_cli.main) and one module per command group.
The top layer: it may import every package below it."""
