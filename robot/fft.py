"""Real FFTs along the last axis for the per-frame signal paths: scipy's pocketfft, called
without scipy.fft's dispatch.

Each call of :func:`scipy.fft.rfft` or :func:`scipy.fft.irfft` passes through scipy's
backend dispatch and argument normalisation before the transform; for the few rows of 512
points a 20 ms frame transforms, that costs more than the transform itself (about 50 000
instructions a call, measured with the project's versions). :func:`rfft` and
:func:`irfft` give the pocketfft routine what scipy.fft gives it for these arguments (the
input zero-padded or cut to ``n`` as a new C-ordered array, the default normalisation,
one worker), so they return the same bits. The module is scipy's own, not its public
API: on import, a probe transform through it must give scipy.fft's bits, forward and
back. With a scipy whose module is elsewhere, is called otherwise or gives other bits,
they are scipy.fft's own functions.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

#: pocketfft's normalisation codes as scipy.fft passes them for ``norm="backward"``:
#: none on the forward transform, 1/n on the inverse.
_FORWARD_NORM, _INVERSE_NORM = 0, 2


def _checked_pocketfft():
    """scipy's pocketfft module if it is where, and is called as, this module expects: a
    padded probe's transform and its inverse give scipy.fft's bits. Else ``None``."""
    try:
        from scipy.fft._pocketfft import pypocketfft as module

        probe = np.zeros((2, 16))
        probe[:, :11] = np.cos(0.37 * np.arange(22.0)).reshape(2, 11)
        spectrum = module.r2c(probe, (-1,), True, _FORWARD_NORM, None, 1)
        back = module.c2r(spectrum, (-1,), 16, False, _INVERSE_NORM, None, 1)
        expected = scipy.fft.rfft(probe[:, :11], 16, axis=-1)
        if (spectrum.tobytes() != expected.tobytes()
                or back.tobytes() != scipy.fft.irfft(expected, 16, axis=-1).tobytes()):
            return None
    except Exception:  # noqa: BLE001 - any layout or signature of a private module
        return None
    return module


_pocketfft = _checked_pocketfft()


def rfft(x: np.ndarray, n: int) -> np.ndarray:
    """:func:`scipy.fft.rfft` ``(x, n, axis=-1)`` of a float64 array, the same bits.

    Parameters
    ----------
    x : np.ndarray
        Real samples, float64, shape ``(..., m)``; zero-padded (or cut) to ``n``.
    n : int
        Transform length, >= 1.

    Returns
    -------
    np.ndarray
        Complex spectrum, shape ``(..., n // 2 + 1)``.
    """
    if _pocketfft is None or x.dtype != np.float64:
        return scipy.fft.rfft(x, n, axis=-1)
    m = x.shape[-1]
    if m < n:
        padded = np.zeros(x.shape[:-1] + (n,))
        padded[..., :m] = x
        x = padded
    elif m > n:
        x = x[..., :n]
    return _pocketfft.r2c(x, (-1,), True, _FORWARD_NORM, None, 1)


def irfft(x: np.ndarray, n: int) -> np.ndarray:
    """:func:`scipy.fft.irfft` ``(x, n, axis=-1)`` of a complex128 spectrum of ``n // 2 + 1``
    bins, the same bits.

    Parameters
    ----------
    x : np.ndarray
        Spectrum, complex128, shape ``(..., n // 2 + 1)``.
    n : int
        Output length, >= 1.

    Returns
    -------
    np.ndarray
        Real signal, shape ``(..., n)``.
    """
    if _pocketfft is None or x.dtype != np.complex128 or x.shape[-1] != n // 2 + 1:
        return scipy.fft.irfft(x, n, axis=-1)
    return _pocketfft.c2r(x, (-1,), n, False, _INVERSE_NORM, None, 1)
