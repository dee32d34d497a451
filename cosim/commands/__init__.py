"""Subcommands of the cosim command line."""
