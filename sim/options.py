"""``OPTION=VALUE`` pairs from the command line into a configuration dataclass.

``dwmod reproduce --set`` and ``dwmod cosim --set`` fill :class:`dwmod.ModelConfig` this
way, and ``dwmod cosim`` and ``dwmod localise-eval`` take ``--localisation`` and
``--tracking`` for the localisation expert's :class:`robot.localisation.LocaliserConfig`
and :class:`~robot.localisation.TrackerConfig` (:func:`add_expert_arguments`).
Each value is parsed by its field's annotation (``bool``, ``int``, ``float`` or ``str``,
or one of them or ``None``, given as ``none``), so a field added to one of those classes
is settable at once; the class's own checks then validate it.
"""

from __future__ import annotations

import argparse
import typing
from dataclasses import fields

from sim.errors import InputError


def option_type(cls, name: str) -> tuple[type, bool] | None:
    """The type the field ``name`` of ``cls`` is parsed as, and whether it may be
    ``None``; ``None`` for a field of another type (a tuple, say), not settable so."""
    hint = typing.get_type_hints(cls)[name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    optional = len(args) < len(typing.get_args(hint))
    kind = args[0] if optional and len(args) == 1 else hint
    return (kind, optional) if kind in (bool, int, float, str) else None


def parse_pairs(pairs: list[str], cls, flag: str, fixed: tuple[str, ...] = (),
                noun: str = "option"):
    """``["idle=rest", "window_frames=20"]`` → a validated ``cls``.

    Parameters
    ----------
    pairs : list of str
        ``OPTION=VALUE``, each naming a field of ``cls``.
    cls : type
        A dataclass whose ``__post_init__`` raises ``ValueError`` for a bad value.
    flag : str
        The command-line option the pairs came from, for messages (``"--set"``).
    fixed : tuple of str
        Fields the command sets itself, which the pairs may not.
    noun : str
        What an option is called in messages (``"model option"``).

    Raises
    ------
    InputError
        Naming ``flag`` and the option, for a pair that is not ``OPTION=VALUE``, an
        unknown or fixed option, a value of the wrong type or one ``cls`` refuses.
    """
    known = [f.name for f in fields(cls)]
    settable = ", ".join(k for k in known if k not in fixed)
    values: dict[str, object] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        field_name = f"{flag} {key}"
        if not sep:
            raise InputError("command line", flag, f"expected OPTION=VALUE, got {pair!r}")
        if key not in known:
            raise InputError("command line", field_name, f"unknown {noun}; known: {settable}")
        if key in fixed:
            raise InputError("command line", field_name, "set by the command itself")
        parsed = option_type(cls, key)
        if parsed is None:
            hint = typing.get_type_hints(cls)[key]
            raise InputError("command line", field_name,
                             f"not settable from the command line (a {hint})")
        kind, optional = parsed
        try:
            if optional and text.lower() == "none":
                values[key] = None
            elif kind is bool:
                if text.lower() not in ("true", "false"):
                    raise ValueError
                values[key] = text.lower() == "true"
            else:
                values[key] = kind(text)
        except ValueError:
            what = {bool: "true or false", int: "an integer", float: "a number"}[kind]
            raise InputError("command line", field_name,
                             f"{text!r} is not {what}" + (" or none" if optional else "")) from None
    try:
        return cls(**values)
    except ValueError as error:
        raise InputError("command line", flag, str(error)) from None


def add_expert_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--localisation OPTION=VALUE`` and ``--tracking OPTION=VALUE`` (each
    repeatable): the localisation expert's options, read by :func:`expert_configs`."""
    parser.add_argument("--localisation", action="append", default=[], metavar="OPTION=VALUE",
                        help="an option of the localisation expert's cues, a field of "
                             "robot.localisation.LocaliserConfig (e.g. noise_weighting=true)")
    parser.add_argument("--tracking", action="append", default=[], metavar="OPTION=VALUE",
                        help="an option of its tracker, a field of "
                             "robot.localisation.TrackerConfig (angles in radians)")


def expert_configs(args: argparse.Namespace) -> tuple:
    """The :class:`~robot.localisation.LocaliserConfig` and
    :class:`~robot.localisation.TrackerConfig` of ``args.localisation`` and
    ``args.tracking``; the sampling rate and the frame length are the command's own.

    Raises
    ------
    InputError
        As :func:`parse_pairs`.
    """
    from robot.localisation import LocaliserConfig, TrackerConfig

    localisation = parse_pairs(args.localisation, LocaliserConfig, "--localisation",
                               fixed=("fs", "frame_s"))
    tracking = parse_pairs(args.tracking, TrackerConfig, "--tracking", fixed=("frame_s",))
    return localisation, tracking
