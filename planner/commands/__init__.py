"""Subcommands of the ``planner`` command line (one module each)."""
