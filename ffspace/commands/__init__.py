"""Subcommands of the ``ffspace`` command line, one module each."""

__all__: list[str] = []  # the modules are imported by ffspace.cli, one per subcommand
