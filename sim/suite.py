"""The command line the evaluation suites share (``localise-eval``, ``vision-eval``):
their ``--out``, ``--quick`` and ``--seed`` options, the checks made before any work, and
the summary lines their handlers print, and their tables' percentages."""

from __future__ import annotations

import argparse
import math

from sim.errors import InputError
from sim.outputs import check_writable


def add_suite_arguments(parser: argparse.ArgumentParser, default_out: str,
                        quick_help: str) -> None:
    """Add ``--out DIR`` (default ``default_out``), ``--quick`` and ``--seed S``."""
    parser.add_argument("--out", default=default_out,
                        help=f"output folder (default: {default_out})")
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--seed", type=int, default=0, help="seed of the suite (default 0)")


def check_suite_arguments(args: argparse.Namespace, files: tuple[str, ...] = ()) -> None:
    """Refuse an output folder that cannot be written (or where one of the ``files`` the
    suite writes is a folder) or a negative seed, before any work."""
    check_writable(args.out, files=files)
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be a non-negative integer, got {args.seed}")


def format_summary(summary: dict) -> str:
    """One ``key: value`` line per summary entry, floats to 4 significant digits."""
    return "\n".join(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}"
                     for key, value in summary.items())


def format_percent(value: float | None, width: int, decimals: int = 1) -> str:
    """A fraction in %, right-aligned in ``width``, or "-" where there was nothing to
    score (``None`` or NaN)."""
    if value is None or math.isnan(value):
        return f"{'-':>{width}}"
    return f"{value:>{width}.{decimals}%}"
