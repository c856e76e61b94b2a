"""Subcommands of the ``mecanav`` CLI, one module each (see :mod:`mecanav.cli`)."""
