"""Subcommands of the ``quadnav`` CLI, one module each (see :mod:`quadnav.cli`)."""
