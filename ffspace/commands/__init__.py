"""Subcommands of the ``ffspace`` command line, one module each."""
