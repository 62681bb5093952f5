"""Vibration modes: natural frequencies and damping ratios, validated.

Every design in this package starts from a :class:`Modes`: the linear modes
``q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = p_i f(t)`` (Eq. 1 of Alshaya and
Alhazza 2022) that a command must leave at rest. The forcing ``p_i`` only scales a
mode's response, so it plays no part in the design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Modes:
    """A set of distinct, underdamped vibration modes.

    Parameters
    ----------
    omega : array_like
        Natural frequencies [rad/s], finite and > 0, pairwise distinct.
    zeta : array_like
        Damping ratios [-], 0 <= zeta < 1: one per mode, or a single value for all.

    Raises
    ------
    ValueError
        With a message naming ``natural_frequencies`` or ``damping_ratios``.

    """

    omega: np.ndarray
    zeta: np.ndarray

    def __init__(self, omega, zeta=(0.0,)):
        w = _as_vector(omega, 'natural_frequencies')
        z = _as_vector(zeta, 'damping_ratios')
        if w.size == 0:
            raise ValueError('natural_frequencies: at least one mode is required')
        if np.any(w <= 0.0):
            raise ValueError(f'natural_frequencies: must be > 0 rad/s, got {w.tolist()}')
        z = one_or_each(z, w.size, 'damping_ratios', 'mode')
        if np.any(z < 0.0) or np.any(z >= 1.0):
            raise ValueError(f'damping_ratios: must satisfy 0 <= zeta < 1, got {z.tolist()}')
        order = np.argsort(w, kind='stable')
        w, z = w[order], z[order]
        # Two equal frequencies give two identical rows of the design system: singular.
        if np.any(np.diff(w) <= 1e-9 * w[1:]):
            raise ValueError(f'natural_frequencies: duplicate values {w.tolist()}')
        w.setflags(write=False)
        z.setflags(write=False)
        object.__setattr__(self, 'omega', w)
        object.__setattr__(self, 'zeta', z)

    def __len__(self):
        """Return the number of modes."""
        return int(self.omega.size)

    def __eq__(self, other):
        """Compare frequencies and damping ratios exactly."""
        return (isinstance(other, Modes) and np.array_equal(self.omega, other.omega)
                and np.array_equal(self.zeta, other.zeta))

    def __hash__(self):
        """Hash the exact values, so designs can be cached per set of modes."""
        return hash((self.omega.tobytes(), self.zeta.tobytes()))

    @property
    def poles(self) -> np.ndarray:
        """Return the upper-half-plane poles ``-zeta omega + i omega sqrt(1 - zeta^2)`` [1/s]."""
        return self.omega * (-self.zeta + 1j * np.sqrt(1.0 - self.zeta ** 2))

    def scaled(self, factor) -> Modes:
        """Return the modes with every frequency multiplied by ``factor`` (damping kept)."""
        return Modes(self.omega * factor, self.zeta)

    def __add__(self, other: Modes) -> Modes:
        """Return the union of two sets of modes (for instance with virtual frequencies)."""
        return Modes(np.concatenate([self.omega, other.omega]),
                     np.concatenate([self.zeta, other.zeta]))


def one_or_each(values: np.ndarray, count: int, name: str, each: str) -> np.ndarray:
    """Return ``values`` (1-D) as ``count`` values: a single one repeated, or one per item.

    The one rule for "one value for all, or one per mode / joint" of the package.

    Raises
    ------
    ValueError
        ``name: expected 1 or count values (one per each), got k`` (``1 value`` for
        a count of 1).

    """
    if values.size == 1:
        return np.full(count, values[0])
    if values.size != count:
        wanted = '1 value' if count == 1 else f'1 or {count} values'
        raise ValueError(f'{name}: expected {wanted} (one per {each}), got {values.size}')
    return values


def _as_vector(values, name) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float)).copy()
    except (TypeError, ValueError):
        raise ValueError(f'{name}: expected a list of numbers, got {values!r}') from None
    if arr.ndim != 1:
        raise ValueError(f'{name}: expected a flat list of numbers, got {values!r}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: values must be finite, got {arr.tolist()}')
    return arr


def sloshing_modes(width, depth, count, zeta=0.01, gravity=9.81) -> Modes:
    """Return the first sloshing modes of a rectangular container (paper Eq. 21).

    Parameters
    ----------
    width : float
        Container width W along the motion [m].
    depth : float
        Still water depth h [m].
    count : int
        Number of modes N.
    zeta : float
        Damping ratio of every mode [-].
    gravity : float
        [m/s^2].

    Returns
    -------
    Modes
        ``omega_i = sqrt((2i-1) pi g / W tanh((2i-1) pi h / W))`` [rad/s], i = 1..N.

    """
    if not (width > 0 and depth > 0 and gravity > 0):
        raise ValueError('sloshing_modes: width, depth and gravity must be > 0')
    k = (2 * np.arange(1, int(count) + 1) - 1) * np.pi / width
    return Modes(np.sqrt(k * gravity * np.tanh(k * depth)), zeta)
