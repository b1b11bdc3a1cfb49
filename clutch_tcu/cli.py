"""``clutch``: the user's entry point.

Each subcommand lives in the package that owns it and exposes two functions::

    add_parser(subparsers) -> argparse.ArgumentParser   # registers its arguments
    run(args) -> int                                    # exit code

Bad input anywhere raises :class:`clutch_plant.config.ConfigError` (or
:class:`InputError`); ``main`` turns it into one line on stderr and exit code 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from clutch_plant.config import ConfigError

#: subcommand -> module implementing add_parser/run (imported lazily, so
#: ``clutch simulate`` never imports rclpy)
SUBCOMMANDS = {
    "simulate": "clutch_plant.simulate_cli",
    "thermal": "clutch_thermal.cli",
    "run": "clutch_tcu.ros.run_cli",
    "analyze": "clutch_analysis.analyze_cli",
    "diagnose": "clutch_analysis.diagnose_cli",
    "generate-measured": "clutch_analysis.generate_cli",
}


def _available():
    mods = {}
    for name, modname in SUBCOMMANDS.items():
        try:
            mods[name] = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            # Only a subcommand whose module is not there yet is skipped; a
            # missing dependency inside an existing module is a real error.
            if exc.name != modname and not modname.startswith(f"{exc.name}."):
                raise
    return mods


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse with the project's bad-input rule: a usage error is ONE line on stderr
    (``clutch <cmd>: error: <what>``, naming the option), exit code 2; ``-h`` still
    prints the full usage.  Sub-parsers inherit the class (``add_subparsers``)."""

    def error(self, message):  # noqa: D102 (argparse API)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} -h)\n")


def build_parser(mods=None) -> argparse.ArgumentParser:
    mods = _available() if mods is None else mods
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
    except ConfigError as exc:
        print(f"clutch {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"clutch {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
