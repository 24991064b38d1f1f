"""The subcommands of the ``charanim`` command that live in their own modules.

Each module has ``add_parser(subparsers)``, which registers the subcommand with
:func:`charanim.cli.build_parser` and sets ``run`` to the function that carries it out.
"""
