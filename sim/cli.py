"""The ``dwmod`` command line.

Each sub-command lives in its own module, which exposes ``register(subparsers)``: it adds
its parser and sets ``func(args) -> int`` as the parser default. This file only gathers
them, turns bad input into one clear line on stderr with exit code 2, and turns Ctrl-C into
exit code 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from sim.errors import InputError

#: Modules that define a sub-command, in the order ``dwmod --help`` lists them.
COMMAND_MODULES = (
    "sim.reproduce",
    "sim.localise_eval",
    "sim.render",
)


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors reported as ``InputError`` (exit code 2, one line)."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="dwmod",
        description="Dynamic Weighting model of the auditory turn-to reflex: label-level "
        "reproduction of the paper and PyBullet co-simulation.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as error:
        print(f"dwmod {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dwmod {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
