"""``--plugin FILE.py``: a user's extensions, without editing the package.

A plugin is a Python file that registers what it adds when it runs: a weighting strategy
in :data:`dwmod.STRATEGIES`, a sound class in :data:`sim.sources.SOURCE_CLASSES`. For
example, ``slow.py``::

    from dwmod import STRATEGIES, dynamic_weight
    from dwmod.weights import Strategy

    class SlowDynamic(Strategy):
        name = "slow"

        def weights(self, inputs):
            return dynamic_weight(inputs.n / 2.0, inputs.incongruent)

    STRATEGIES["slow"] = SlowDynamic

then ``dwmod reproduce --plugin slow.py --strategy dynamic,slow``, or the same options to
``dwmod cosim``. The commands load their plugins before they check their other options,
and ``dwmod cosim`` loads them again in each of its worker processes, which start afresh.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import traceback
from pathlib import Path

from sim.errors import InputError

#: The plugins loaded in this process, resolved paths, in the order they were loaded.
_LOADED: list[str] = []


def add_plugin_argument(parser) -> None:
    """Add ``--plugin FILE.py`` (repeatable) to a command's parser."""
    parser.add_argument("--plugin", action="append", default=[], metavar="FILE.py",
                        dest="plugins",
                        help="a Python file run first, which registers strategies "
                             "(dwmod.STRATEGIES) or sound classes "
                             "(sim.sources.SOURCE_CLASSES); repeatable")


def load_plugins(paths) -> None:
    """Run each plugin file once in this process (a file already loaded is skipped).

    Raises
    ------
    InputError
        When a file does not exist or is not a ``.py`` file, or when running it raises:
        the message names the file, the line in it and the exception.
    """
    for text in paths:
        path = Path(text)
        if not path.is_file():
            raise InputError("command line", "--plugin", f"{text}: no such file")
        if path.suffix != ".py":
            raise InputError("command line", "--plugin", f"{text}: not a .py file")
        resolved = str(path.resolve())
        if resolved in _LOADED:
            continue
        # a module name of its own, so that the classes it defines can be pickled by name
        name = f"dwmod_plugin_{path.stem}_{hashlib.sha1(resolved.encode()).hexdigest()[:8]}"
        spec = importlib.util.spec_from_file_location(name, resolved)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as error:  # noqa: BLE001 - the user's code: any exception is bad input
            del sys.modules[name]
            frames = [f for f in traceback.extract_tb(error.__traceback__)
                      if f.filename == resolved]
            line = error.lineno if isinstance(error, SyntaxError) and error.filename == resolved \
                else frames[-1].lineno if frames else None
            where = f"line {line}" if line else "--plugin"
            raise InputError(text, where, f"{type(error).__name__}: {error}") from None
        _LOADED.append(resolved)


def loaded() -> tuple[str, ...]:
    """The plugins loaded in this process (for worker processes to load them too)."""
    return tuple(_LOADED)
