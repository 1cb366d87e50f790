"""Command-line entry point: one sub-command per module, wired here and nowhere else."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aacmm_daemon import __version__

COMMANDS: dict[str, str] = {
    "serve": "aacmm_daemon.cli.serve",
    "emulate": "aacmm_daemon.cli.emulate",
    "fk": "aacmm_daemon.cli.fk",
    "calibrate": "aacmm_daemon.cli.calibrate",
    "verify": "aacmm_daemon.cli.verify",
    "guide": "aacmm_daemon.cli.guide",
}


def build_parser() -> argparse.ArgumentParser:
    """Each command module contributes its own sub-parser, so commands stay independent."""
    parser = argparse.ArgumentParser(
        prog="aacmm-daemon",
        description="Device daemon, calibration and verification tools for articulated-arm CMMs.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        command = sub.add_parser(
            name,
            help=module.HELP,
            description=module.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args._run(args))


if __name__ == "__main__":
    sys.exit(main())
