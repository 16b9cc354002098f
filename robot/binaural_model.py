"""The spherical-head model of binaural cues, shared by synthesis and localisation.

One implementation of the interaural time difference (Woodworth's far-field formula, and
Kuhn's low-frequency variant), of its inverse, and of Brown & Duda's head-shadow filter.
:mod:`sim.binaural` renders ear signals with it; :mod:`robot.localisation` inverts it.

Conventions
-----------
- The *lateral angle* ``lateral`` (radians, in ``[-pi/2, pi/2]``) is the angle between the
  source direction and the median plane; positive towards the left ear. For a source in
  the horizontal plane at head azimuth ``phi`` (counter-clockwise from the nose, +pi/2 =
  left), ``lateral = asin(sin(phi))``: a source in front and its mirror image behind the
  interaural axis have the same lateral angle (the cone of confusion).
- The ITD is ``t_right - t_left``, seconds: positive when the left ear leads, i.e. for a
  source on the left.
- The angle of incidence at one ear, ``incidence`` (radians, in ``[0, pi]``), is the angle
  between the source direction and that ear's outward axis (0 = facing the ear).

References
----------
.. [1] R. S. Woodworth, *Experimental Psychology*. New York: Holt, 1938 (the spherical-head
   ITD ``(a/c)(theta + sin theta)``).
.. [2] G. F. Kuhn, "Model for the interaural time differences in the azimuthal plane,"
   *J. Acoust. Soc. Am.* 62(1), 157-167, 1977 (low-frequency ITD ``3 (a/c) sin theta``).
.. [3] C. P. Brown and R. O. Duda, "A structural model for binaural sound synthesis,"
   *IEEE Trans. Speech Audio Process.* 6(5), 476-488, 1998, Eqs. (2)-(3) (head shadow).
"""

from __future__ import annotations

import math

import numpy as np

#: Radius of the spherical head, metres (Brown & Duda's average head; the robot's ears sit
#: at +-0.0875 m on the head's y axis).
HEAD_RADIUS_M = 0.0875
#: Speed of sound in air at about 20 degrees C, m/s.
SPEED_OF_SOUND_M_S = 343.0
#: Brown & Duda's minimum high-frequency gain of the head-shadow filter, at ``THETA_MIN``.
ALPHA_MIN = 0.1
#: Brown & Duda's angle of incidence of deepest shadow, radians (150 degrees).
THETA_MIN = np.deg2rad(150.0)

ITD_MODELS = ("woodworth", "kuhn")

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: Largest ``u = theta + sin theta`` of Woodworth's formula (``theta = pi/2``).
_U_MAX = math.pi / 2 + 1.0
#: Arrays up to this size are inverted element by element with :mod:`math` (the same
#: operations, without numpy's per-call overhead on tiny arrays).
_SCALAR_INVERSION_MAX = 16


def woodworth_itd(lateral, radius: float = HEAD_RADIUS_M,
                  speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """Interaural time difference of a far source on a rigid sphere (Woodworth).

    Parameters
    ----------
    lateral : array_like
        Lateral angle, radians, any shape, in ``[-pi/2, pi/2]`` (+ = left).
    radius : float
        Head radius ``a``, metres.
    speed_of_sound : float
        ``c``, m/s.

    Returns
    -------
    np.ndarray
        ITD ``t_right - t_left``, seconds, same shape as ``lateral``; at most ``(a/c)(pi/2 +
        1)`` (0.656 ms for the default head).

    References
    ----------
    Woodworth (1938): ``ITD = (a/c)(theta + sin theta)``, odd in ``theta``.
    """
    lateral = np.asarray(lateral, dtype=float)
    # ITD = (a/c) (theta + sin theta)
    return radius / speed_of_sound * (lateral + np.sin(lateral))


def kuhn_itd(lateral, radius: float = HEAD_RADIUS_M,
             speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """Low-frequency (below about 500 Hz) ITD of a rigid sphere (Kuhn).

    Parameters
    ----------
    lateral : array_like
        Lateral angle, radians, any shape (+ = left).
    radius, speed_of_sound : float
        Head radius, metres; speed of sound, m/s.

    Returns
    -------
    np.ndarray
        ITD ``t_right - t_left``, seconds; at most ``3 a / c`` (0.765 ms).

    References
    ----------
    Kuhn (1977): ``ITD = 3 (a/c) sin theta`` at low frequencies.
    """
    lateral = np.asarray(lateral, dtype=float)
    # ITD = 3 (a/c) sin theta
    return 3.0 * radius / speed_of_sound * np.sin(lateral)


def itd(lateral, model: str = "woodworth", radius: float = HEAD_RADIUS_M,
        speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """ITD of ``lateral`` (radians) under ``model`` (``"woodworth"`` or ``"kuhn"``), seconds."""
    if model == "woodworth":
        return woodworth_itd(lateral, radius, speed_of_sound)
    if model == "kuhn":
        return kuhn_itd(lateral, radius, speed_of_sound)
    raise ValueError(f"itd model must be one of {ITD_MODELS}, got {model!r}")


def max_itd(model: str = "woodworth", radius: float = HEAD_RADIUS_M,
            speed_of_sound: float = SPEED_OF_SOUND_M_S) -> float:
    """The largest ITD the model produces (source on the interaural axis), seconds."""
    return float(itd(np.pi / 2, model, radius, speed_of_sound))


def lateral_from_itd(itd_s, model: str = "woodworth", radius: float = HEAD_RADIUS_M,
                     speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """Invert the ITD model: the lateral angle whose ITD is ``itd_s``.

    Parameters
    ----------
    itd_s : array_like
        ITD ``t_right - t_left``, seconds, any shape. Values beyond the model's maximum are
        clipped to it (lateral angle +-pi/2).
    model : {"woodworth", "kuhn"}
    radius, speed_of_sound : float
        Head radius, metres; speed of sound, m/s.

    Returns
    -------
    np.ndarray
        Lateral angle, radians, in ``[-pi/2, pi/2]``, same shape as ``itd_s``.

    Notes
    -----
    Woodworth's ``u = theta + sin theta`` is solved by Newton's method, ``theta <- theta -
    (theta + sin theta - u) / (1 + cos theta)``, from the start ``theta = u / 2`` (exact at
    0, within 0.07 rad elsewhere); five steps reach machine precision over the range.
    Arrays of up to 16 values (a frame's few sources) are solved value by value with
    :mod:`math`, by the same operations and to the same bits, without numpy's per-call
    overhead.

    References
    ----------
    Woodworth (1938); Kuhn (1977).
    """
    itd_s = np.asarray(itd_s, dtype=float)
    if model == "kuhn":
        # sin theta = ITD c / (3 a)
        return np.arcsin(np.clip(itd_s * speed_of_sound / (3.0 * radius), -1.0, 1.0))
    if model != "woodworth":
        raise ValueError(f"itd model must be one of {ITD_MODELS}, got {model!r}")
    if itd_s.size <= _SCALAR_INVERSION_MAX:
        # u = theta + sin theta = ITD c / a, per value
        lateral = [_woodworth_lateral(value * speed_of_sound / radius)
                   for value in itd_s.ravel().tolist()]
        lateral = np.array(lateral).reshape(itd_s.shape)
        return lateral[()] if lateral.ndim == 0 else lateral
    # u = theta + sin theta = ITD c / a
    u = np.clip(itd_s * speed_of_sound / radius, -(np.pi / 2 + 1.0), np.pi / 2 + 1.0)
    sign = np.sign(u)
    u = np.abs(u)
    theta = 0.5 * u
    for _ in range(5):
        # theta <- theta - f / f', f = theta + sin theta - u, f' = 1 + cos theta
        theta = theta - (theta + np.sin(theta) - u) / (1.0 + np.cos(theta))
    return sign * np.clip(theta, 0.0, np.pi / 2)


def _woodworth_lateral(u: float) -> float:
    """The lateral angle of ``u = ITD c / a`` (Woodworth), as :func:`lateral_from_itd` computes
    it for arrays, for one Python float."""
    u = min(max(u, -_U_MAX), _U_MAX)
    sign = 1.0 if u > 0.0 else -1.0 if u < 0.0 else abs(u)  # np.sign: 0 at +-0, NaN at NaN
    u = abs(u)
    theta = 0.5 * u
    for _ in range(5):
        # theta <- theta - f / f', f = theta + sin theta - u, f' = 1 + cos theta
        theta = theta - (theta + math.sin(theta) - u) / (1.0 + math.cos(theta))
    return sign * min(max(theta, 0.0), _PI / 2)


def head_shadow_alpha(incidence) -> np.ndarray:
    """High-frequency gain ``alpha`` of Brown & Duda's head-shadow filter.

    Parameters
    ----------
    incidence : array_like
        Angle between the source direction and the ear's outward axis, radians, in
        ``[0, pi]``, any shape.

    Returns
    -------
    np.ndarray
        ``alpha``, dimensionless, in ``[ALPHA_MIN, 2]``: 2 (+6 dB) facing the ear, 0.1
        (-20 dB) at 150 degrees, rising again behind (the bright spot).

    References
    ----------
    Brown & Duda (1998), Eq. (3): ``alpha(theta) = (1 + alpha_min/2) + (1 - alpha_min/2)
    cos(theta / theta_min * pi)``, ``alpha_min = 0.1``, ``theta_min = 150 deg``.
    """
    incidence = np.asarray(incidence, dtype=float)
    # alpha = (1 + a_min/2) + (1 - a_min/2) cos(theta / theta_min * pi)
    return (1.0 + ALPHA_MIN / 2) + (1.0 - ALPHA_MIN / 2) * np.cos(incidence / THETA_MIN * np.pi)


def head_shadow_response(frequency_hz, alpha, radius: float = HEAD_RADIUS_M,
                         speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """Complex frequency response of Brown & Duda's one-pole, one-zero head-shadow filter.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz, shape ``(F,)``.
    alpha : array_like
        High-frequency gains from :func:`head_shadow_alpha`, any shape ``S``.
    radius, speed_of_sound : float
        Head radius, metres; speed of sound, m/s.

    Returns
    -------
    np.ndarray
        ``H``, complex, shape ``S + (F,)``: 1 at DC, ``alpha`` at high frequencies, corner
        at ``omega = 2 c / a`` (1.25 kHz for the default head), i.e. time constant
        ``tau = a / (2 c)``.

    References
    ----------
    Brown & Duda (1998), Eq. (2): ``H(omega, theta) = (1 + j alpha omega / (2 omega_0)) /
    (1 + j omega / (2 omega_0))``, ``omega_0 = c / a``.
    """
    omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    alpha = np.asarray(alpha, dtype=float)[..., None]
    tau = radius / (2.0 * speed_of_sound)  # 1 / (2 omega_0) = a / (2 c)
    # H = (1 + j alpha omega tau) / (1 + j omega tau)
    return (1.0 + 1j * alpha * omega * tau) / (1.0 + 1j * omega * tau)


def head_shadow_gain(frequency_hz, alpha, radius: float = HEAD_RADIUS_M,
                     speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """``|H|`` of :func:`head_shadow_response`, shape ``alpha.shape + (F,)``, dimensionless.

    References
    ----------
    Brown & Duda (1998), Eq. (2): ``|H|^2 = (1 + alpha^2 omega^2 tau^2) / (1 + omega^2
    tau^2)``, ``tau = a / (2 c)``.
    """
    omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    alpha = np.asarray(alpha, dtype=float)[..., None]
    wt2 = (omega * radius / (2.0 * speed_of_sound)) ** 2
    # |H| = sqrt((1 + alpha^2 (omega tau)^2) / (1 + (omega tau)^2))
    return np.sqrt((1.0 + alpha**2 * wt2) / (1.0 + wt2))


def ear_incidence(lateral) -> tuple[np.ndarray, np.ndarray]:
    """Angles of incidence at the left and right ears of a source at ``lateral`` (radians).

    Returns
    -------
    (np.ndarray, np.ndarray)
        ``(incidence_left, incidence_right)``, radians, in ``[0, pi]``:
        ``pi/2 - lateral`` and ``pi/2 + lateral``.
    """
    lateral = np.asarray(lateral, dtype=float)
    return np.pi / 2 - lateral, np.pi / 2 + lateral


def ild_db(lateral, frequency_hz, radius: float = HEAD_RADIUS_M,
           speed_of_sound: float = SPEED_OF_SOUND_M_S) -> np.ndarray:
    """Interaural level difference of the head-shadow model, left over right, dB.

    Parameters
    ----------
    lateral : array_like
        Lateral angle, radians, shape ``S`` (+ = left).
    frequency_hz : array_like
        Frequencies, Hz, shape ``(F,)``.

    Returns
    -------
    np.ndarray
        ``20 log10(|H_left| / |H_right|)``, dB, shape ``S + (F,)``; positive for a source on
        the left.

    References
    ----------
    Brown & Duda (1998), Eqs. (2)-(3).
    """
    inc_left, inc_right = ear_incidence(lateral)
    gain_left = head_shadow_gain(frequency_hz, head_shadow_alpha(inc_left), radius, speed_of_sound)
    gain_right = head_shadow_gain(frequency_hz, head_shadow_alpha(inc_right), radius,
                                  speed_of_sound)
    # ILD = 20 log10(|H_L| / |H_R|)
    return 20.0 * np.log10(gain_left / gain_right)


def mirror_azimuth(azimuth, head_yaw) -> np.ndarray:
    """The mirror image of a world azimuth through the interaural axis of a head at
    ``head_yaw``: ``2 yaw + pi - azimuth``, wrapped to ``[-pi, pi)``. A source there has the
    same lateral angle, so the same ITD and ILD."""
    yaw = np.asarray(head_yaw, dtype=float)
    return wrap_angle(2.0 * yaw + np.pi - np.asarray(azimuth, dtype=float))


def wrap_angle(angle) -> np.ndarray:
    """Wrap radians to ``[-pi, pi)``, any shape."""
    # wrap(a) = (a + pi) mod 2 pi - pi
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def wrap_angle_float(angle: float) -> float:
    """:func:`wrap_angle` of one angle, for per-track bookkeeping where numpy's call overhead
    would dominate.

    Parameters
    ----------
    angle : float
        Radians.

    Returns
    -------
    float
        The angle wrapped to ``[-pi, pi)``, radians: the same value as :func:`wrap_angle`
        (Python's float modulo and numpy's both take the sign of the divisor).
    """
    # wrap(a) = (a + pi) mod 2 pi - pi
    return (angle + _PI) % _TWO_PI - _PI


def head_yaw_from_rotation(rotation) -> float:
    """Yaw of a head rotation matrix, radians: the world azimuth of the head's +x axis.

    Parameters
    ----------
    rotation : array_like
        Head-to-world rotation matrix, shape ``(3, 3)``; its columns are the head's axes in
        world coordinates.
    """
    rotation = np.asarray(rotation, dtype=float)
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))
