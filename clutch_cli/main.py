"""``clutch``: the user's entry point.

Each subcommand is a module of this package that exposes two functions::

    add_parser(subparsers) -> argparse.ArgumentParser   # registers its arguments
    run(args) -> int                                    # exit code

Bad input anywhere raises :class:`clutch_core.config.ConfigError` (or
:class:`InputError`); ``main`` turns it into one line on stderr and exit code 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import sys

from clutch_cli import analyze, diagnose, generate, run, simulate, sweep, thermal
from clutch_core.errors import InputError

#: subcommand -> module implementing add_parser/run (``clutch run`` loads its rclpy side only
#: when it runs, so ``clutch simulate`` never imports rclpy)
SUBCOMMANDS = {
    "simulate": simulate,
    "thermal": thermal,
    "run": run,
    "analyze": analyze,
    "diagnose": diagnose,
    "generate-measured": generate,
    "sweep": sweep,
}


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse with the project's bad-input rule: a usage error is ONE line on stderr
    (``clutch <cmd>: error: <what>``, naming the option), exit code 2; ``-h`` still
    prints the full usage.  Sub-parsers inherit the class (``add_subparsers``)."""

    def error(self, message):  # noqa: D102 (argparse API)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} -h)\n")


def build_parser(mods=None) -> argparse.ArgumentParser:
    mods = SUBCOMMANDS if mods is None else mods
    parser = OneLineArgumentParser(prog="clutch", description="Virtual dry-clutch TCU")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, mod in mods.items():
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"clutch {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"clutch {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
