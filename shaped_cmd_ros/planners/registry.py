"""The methods: one table of name, planner builder, and the options each one takes.

Every list of methods in the package (the ``method`` parameter's check and description,
``design --compare``, the demo's defaults) reads this table, and so does the check that a
configuration sets no option its method would ignore. Adding a method is a module with
its planner and builder, and one line here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..commands import impulse, pic, wic
from ..design import DesignError
from . import ruckig, shaped, torb
from .base import Planner

#: The options of the shaped (PIC and WIC) designs: parameter names of ``shaper``.
SHAPED_OPTIONS = frozenset({'command_length', 'minimum_time', 'frequency_tolerance',
                            'damping_tolerance', 'residual_tolerance', 'derivative_modes',
                            'extra_frequencies'})


@dataclass(frozen=True)
class Method:
    """One entry of the registry.

    Attributes
    ----------
    name : str
        The value of the ``method`` parameter.
    build : callable
        ``build(cfg) -> Planner`` for a validated
        :class:`~shaped_cmd_ros.config.ShaperConfig`; raises
        :class:`~shaped_cmd_ros.design.DesignError` when the request cannot be met.
    options : frozenset of str
        The optional parameters that the method takes; any other of :data:`OPTIONS` set
        away from its default is a configuration error.
    summary : str
        One line for ``--help`` texts and the README.

    """

    name: str
    build: Callable[[object], Planner]
    options: frozenset = frozenset()
    summary: str = ''


REGISTRY = {m.name: m for m in (
    Method('pic', shaped.builder(pic.FAMILY), SHAPED_OPTIONS,
           'Polynomial Input Command, zero residual in every design mode'),
    Method('wic', shaped.builder(wic.FAMILY), SHAPED_OPTIONS,
           'Waveform Input Command, zero residual in every design mode'),
    Method('torb', torb.build, summary='time-optimal rigid-body move, unshaped reference'),
    Method('zv', torb.shaped_by(impulse.zv), summary='TORB with a ZV shaper per mode (MMZV)'),
    Method('zvd', torb.shaped_by(impulse.zvd),
           summary='TORB with a ZVD shaper per mode (MMZVD)'),
    Method('ei', torb.shaped_by(impulse.ei), summary='TORB with a 5 % EI shaper per mode'),
    Method('ruckig', ruckig.build, frozenset({'max_jerk'}),
           summary='Ruckig time-optimal profile, jerk-limited with max_jerk'),
)}

#: The method names, in the registry's order.
METHODS = tuple(REGISTRY)
#: Every optional parameter that some method takes.
OPTIONS = frozenset().union(*(m.options for m in REGISTRY.values()))


def taking(option: str) -> list[str]:
    """Return the names of the methods that take ``option``."""
    return [m.name for m in REGISTRY.values() if option in m.options]


def make_planner(cfg) -> Planner:
    """Return the planner that a validated configuration asks for.

    Every method's command length is held to ``max_command_length`` (the shaped designs
    search no further; an impulse shaper of a slow mode is refused here).

    Raises
    ------
    DesignError
        An unknown method, or a request that cannot be met.

    """
    method = REGISTRY.get(cfg.method)
    if method is None:
        raise DesignError(f'unknown method {cfg.method!r}; expected one of '
                          + ', '.join(METHODS))
    planner = method.build(cfg)
    if planner.command_length > cfg.max_command_length:
        raise DesignError(f'{cfg.method} needs a command length of '
                          f'{planner.command_length:.4g} s > max_command_length '
                          f'{cfg.max_command_length:g} s: raise max_command_length, or '
                          'check natural_frequencies (the slowest mode sets the length)')
    return planner
