"""``smart-beam``: design report, offline experiment, benchmark, and the ROS 2 bringup."""

from __future__ import annotations

import argparse
from importlib import import_module
import sys

from .cli_args import PROG, run_command
from .config import ConfigError

#: The subcommands in the order ``smart-beam --help`` lists them: ``(name, module)``. A module
#: offers ``add_parser(subparsers)`` and ``run(args)`` (:mod:`.cli_args`); ``None`` marks the
#: commands that still parse their own options (``compare``, and ``run``, which another
#: package registers), reached through :data:`PASSTHROUGH`.
COMMANDS = (
    ('design', 'smart_beam_core.cli_design'),
    ('simulate', 'smart_beam_core.cli_simulate'),
    ('bench', 'smart_beam_core.bench'),
    ('robustness', 'smart_beam_core.robustness'),
    ('limit', 'smart_beam_core.limit'),
    ('compare', None),
    ('campaign', 'smart_beam_core.campaign'),
    ('identify', 'smart_beam_core.identify'),
    ('score', 'smart_beam_core.score'),
    ('run', None),
)

#: Help lines of the commands that parse their own options.
PASSTHROUGH_HELP = {
    'compare': 'every control law on mismatched plants, against the limit',
    'run': 'the closed-loop experiment over ROS 2 (plant, controller, logger)',
}


def cmd_compare(argv) -> int:
    """Run ``smart-beam compare``, which parses its own options."""
    from .compare import main

    return main(argv)


def _run_identify(args) -> int:
    """Run ``smart-beam identify`` with the module of its ``--input``."""
    from . import force_response, identify

    return (force_response if args.input == 'tip_force' else identify).run(args)


#: Entry point group of the commands other packages add: ``run`` (the ROS 2 package
#: smart_beam registers ``smart_beam.bringup:main``), so that the core never imports them.
COMMAND_GROUP = 'smart_beam_core.commands'


def registered_commands() -> dict:
    """Return the commands installed packages register, ``{name: entry point}``."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=COMMAND_GROUP)}


def cmd_registered(name: str, argv) -> int:
    """Run the command ``name`` another package registered, with its own options."""
    ep = registered_commands().get(name)
    if ep is None:
        print(f'smart-beam {name}: no installed package provides this command (the ROS 2 '
              f'package smart_beam provides run)', file=sys.stderr)
        return 2
    try:
        main = ep.load()
    except ImportError as exc:
        print(f'smart-beam {name}: {ep.value} is not importable ({exc})', file=sys.stderr)
        return 2
    return main(argv)


#: The commands whose whole argument list goes to their own ``main(argv)``.
PASSTHROUGH = {
    'compare': cmd_compare,
    'run': lambda argv: cmd_registered('run', argv),
}


def build_parser(only: str | None = None):
    """
    Return the ``smart-beam`` parser and ``{name: subcommand parser}``.

    Parameters
    ----------
    only : str, optional
        Register this command's options alone: the other command modules stay unimported,
        which keeps a command's start as quick as its own imports.

    """
    ap = argparse.ArgumentParser(prog=PROG,
                                 description='Piezoelectric smart beam with sliding mode control.')
    sub = ap.add_subparsers(dest='command', required=True)
    parsers = {}
    for name, module in COMMANDS:
        if only is not None and name != only:
            continue
        if module is None:
            parsers[name] = sub.add_parser(name, help=PASSTHROUGH_HELP[name], add_help=False)
        else:
            parsers[name] = import_module(module).add_parser(sub)
    return ap, parsers


def main(argv=None) -> int:
    """Entry point of the ``smart-beam`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in PASSTHROUGH:
        return PASSTHROUGH[argv[0]](argv[1:])
    known = {name for name, _ in COMMANDS}
    ap, parsers = build_parser(argv[0] if argv and argv[0] in known else None)
    args, unknown = ap.parse_known_args(argv)
    parser = parsers[args.command]
    if unknown:
        parser.error(f'unrecognized arguments: {" ".join(unknown)}')
    run = (_run_identify if args.command == 'identify'
           else import_module(dict(COMMANDS)[args.command]).run)
    try:
        return run_command(parser, run, args)
    except ConfigError as exc:
        print(f'smart-beam {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
