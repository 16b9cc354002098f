"""robot.fft: scipy.fft's real transforms, called without its dispatch, to the bit."""

import numpy as np
import pytest
import scipy.fft

from robot import fft


@pytest.mark.parametrize("rows, samples, n_fft", [(2, 320, 512), (6, 384, 512), (10, 384, 512),
                                                  (3, 700, 1024), (2, 512, 512), (2, 600, 512)])
def test_the_transforms_are_scipy_ffts_to_the_bit(rows, samples, n_fft):
    # the same pocketfft routine with the arguments scipy.fft gives it: padded, exact and
    # cut inputs, and the inverse of a stack of spectra, give scipy.fft's bits
    rng = np.random.default_rng(rows + samples)
    for scale in (1e-6, 1.0, 1e3):
        block = scale * rng.standard_normal((rows, samples))
        block[0] = 0.0
        ours, theirs = fft.rfft(block, n_fft), scipy.fft.rfft(block, n_fft, axis=-1)
        assert ours.shape == theirs.shape and ours.tobytes() == theirs.tobytes()
        stack = np.stack([ours[:2] * ours[-1], ours[:2]])     # (2, 2, n_fft // 2 + 1)
        back, expected = fft.irfft(stack, n_fft), scipy.fft.irfft(stack, n_fft, axis=-1)
        assert back.shape == expected.shape and back.tobytes() == expected.tobytes()


def test_other_inputs_go_to_scipy_fft():
    # integers, float32 and a spectrum of another length are scipy.fft's to convert
    x = np.arange(12).reshape(2, 6)
    assert fft.rfft(x, 8).tobytes() == scipy.fft.rfft(x, 8, axis=-1).tobytes()
    y = x.astype(np.float32)
    assert fft.rfft(y, 8).dtype == scipy.fft.rfft(y, 8, axis=-1).dtype
    spectrum = scipy.fft.rfft(x.astype(float), 8, axis=-1)
    assert fft.irfft(spectrum, 12).tobytes() == scipy.fft.irfft(spectrum, 12, axis=-1).tobytes()


def test_the_private_routine_is_used_only_when_it_checks_out(monkeypatch):
    # on this scipy the module is found and gives scipy.fft's bits; one that gives other
    # bits (here a forward transform scaled by 2) is not used
    from scipy.fft._pocketfft import pypocketfft

    assert fft._pocketfft is pypocketfft

    import types

    import scipy.fft._pocketfft

    wrong = types.SimpleNamespace(r2c=lambda x, *args: 2.0 * pypocketfft.r2c(x, *args),
                                  c2r=pypocketfft.c2r)
    monkeypatch.setattr(scipy.fft._pocketfft, "pypocketfft", wrong)
    assert fft._checked_pocketfft() is None
