"""The ``cartpush`` command line (also ``python -m cartpush``).

Every subcommand writes ``DIR/metrics.json``; bad input exits non-zero with one line
naming the problem and writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from cartpush import __version__


class InputError(Exception):
    """Bad input from the command line: reported as one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cartpush",
        description="Maneuverable planning and adaptive control for dual-arm robot cart-pushing.",
    )
    parser.add_argument("--version", action="version", version=f"cartpush {__version__}")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.run(args)
    except InputError as err:
        print(f"cartpush {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
