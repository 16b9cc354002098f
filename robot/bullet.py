"""Starting a PyBullet client without letting PyBullet's C-level output through.

PyBullet writes its build banner to the C-level stderr when it is imported, ``argv[0]=``
to the C-level stdout when a client connects, and URDF warnings to the C-level stdout when
a file is loaded. None of that goes through :data:`sys.stdout`, so it cannot be captured
from Python: :func:`silenced_c_output` points file descriptors 1 and 2 at ``/dev/null``
around those calls. Everything else uses a :class:`BulletClient` passed around explicitly;
there is no module-level client.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from typing import Iterator


@contextlib.contextmanager
def silenced_c_output() -> Iterator[None]:
    """Send everything written to file descriptors 1 and 2 to ``/dev/null`` meanwhile.

    Python's own streams and the C library's buffers are flushed on the way in and out, so
    nothing written inside leaks out later and nothing written before is lost. Where the
    descriptors cannot be duplicated (closed streams), the body runs unchanged.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: push out what the C library buffered while output was silenced."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


with silenced_c_output():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "RendererError", "direct_client", "pybullet", "silenced_c_output"]


class RendererError(RuntimeError):
    """The requested renderer (the EGL plugin) cannot be used on this machine."""


class _BoundClient(BulletClient):
    """A :class:`BulletClient` that binds each PyBullet function to its client once.

    The base class looks the function up and wraps it in a new ``functools.partial`` at
    every call (a loop frame makes about twenty); here the first call keeps the partial
    on the instance, so later calls find it as a plain attribute.
    """

    def __getattr__(self, name):
        attribute = super().__getattr__(name)
        if name == "disconnect":
            # the kept functions carry the client's id, which a new client may be given
            for kept in [key for key, value in self.__dict__.items()
                         if isinstance(value, functools.partial)]:
                del self.__dict__[kept]
        elif isinstance(attribute, functools.partial):
            self.__dict__[name] = attribute
        return attribute


def direct_client(*, egl: bool = False) -> BulletClient:
    """A new off-screen PyBullet client (``DIRECT`` mode).

    Parameters
    ----------
    egl : bool
        Load the EGL renderer plugin. It must be loaded before any body is created (it
        renders an empty scene otherwise), so it is loaded here, first.

    Raises
    ------
    RendererError
        When ``egl`` is asked for and the plugin cannot be loaded.
    """
    with silenced_c_output():
        client = _BoundClient(connection_mode=pybullet.DIRECT)
    if egl:
        load_egl_plugin(client)
    return client


def load_egl_plugin(client: BulletClient) -> int:
    """Load the EGL renderer plugin into ``client``; return the plugin id.

    Raises
    ------
    RendererError
        When the plugin is not part of this PyBullet build or refuses to start (no EGL
        driver, no display device).
    """
    import importlib.util

    spec = importlib.util.find_spec("eglRenderer")
    if spec is None or spec.origin is None:
        raise RendererError("the EGL renderer plugin (module eglRenderer) is not part of this "
                            "PyBullet build; use the tiny renderer instead")
    with silenced_c_output():
        plugin = client.loadPlugin(spec.origin, "_eglRendererPlugin")
    if plugin < 0:
        raise RendererError(f"the EGL renderer plugin at {spec.origin} could not be loaded "
                            "(no EGL device?); use the tiny renderer instead")
    return plugin
