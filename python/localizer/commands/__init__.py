"""Subcommands of the ``localizer`` command line, one module each (see ``localizer.cli``)."""
