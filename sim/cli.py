"""The ``dwmod`` command line.

Each sub-command lives in its own module, which exposes ``register(subparsers)``: it adds
its parser and sets ``func(args) -> int`` as the parser default. Only the module of the
command being run is imported, so ``dwmod reproduce`` does not pay for PyBullet or
filterpy. This file turns bad input into one clear line on stderr with exit code 2, and
Ctrl-C, or SIGTERM (a job scheduler's or ``kill``'s stop), into exit code 130: both raise
``KeyboardInterrupt``, so a command that keeps what it logged so far on Ctrl-C does so on
SIGTERM too, and one that writes nothing until done leaves nothing half-written.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading

from sim.errors import InputError

#: Sub-commands: name → (module defining it, one-line help), in ``dwmod --help`` order.
COMMANDS = {
    "reproduce": ("sim.reproduce",
                  "the paper's label-level evaluation of the weighting strategies"),
    "render": ("sim.render", "the head camera's view beside a top-down map of a scenario"),
    "localise-eval": ("sim.localise_eval", "localisation-accuracy suite"),
    "vision-eval": ("sim.vision_eval", "visual-label expert against the rendered ground truth"),
    "cosim": ("sim.cosim_run", "closed-loop co-simulation: DWmod turns the PyBullet head"),
    "fire-turns": ("sim.fire_turns",
                   "why each fire turn of a dwmod cosim folder came in time or not"),
}


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors reported as ``InputError`` (exit code 2, one line).

    A sub-command's description is the first paragraph of its module's docstring; the
    reST literal marks are left out of it, as a terminal shows them as they are."""

    def __init__(self, *args, description: str | None = None, **kwargs):
        if description is not None:
            description = description.replace("``", "")
        super().__init__(*args, description=description, **kwargs)

    def error(self, message: str):  # noqa: D102 - argparse API
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


class _Version(argparse.Action):
    """``--version``: the package version (for bug reports). argparse's own version
    action wants the string when the parser is built, which would import :mod:`dwmod`
    (numpy and the model, about 0.17 s) for every ``dwmod --help``; this imports it only
    when asked."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from dwmod import __version__

        print(f"{parser.prog} {__version__}")
        parser.exit(0)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; the full options of only the command named in ``argv``."""
    parser = _Parser(
        prog="dwmod",
        description="Dynamic Weighting model of the auditory turn-to reflex: label-level "
        "reproduction of the paper and PyBullet co-simulation.",
    )
    parser.add_argument("--version", action=_Version)
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, summary) in COMMANDS.items():
        if name == chosen:
            importlib.import_module(module).register(subparsers)
        else:
            subparsers.add_parser(name, help=summary)
    return parser


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser(argv).parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    try:
        return int(args.func(args) or 0)
    except InputError as error:
        print(f"dwmod {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dwmod {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
