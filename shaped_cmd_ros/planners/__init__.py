"""Planners: one per family of methods, and the registry that names them.

``base`` holds the :class:`~.base.Planner` protocol, ``registry`` the table of methods;
``shaped`` (PIC, WIC), ``torb`` (TORB and the impulse-shaped TORB) and ``ruckig`` the
planners themselves; ``assist`` the velocity requests of the operator assist that they
share, ``xy`` two-axis PIC/WIC moves.
"""

from .base import Planner
from .registry import METHODS, REGISTRY, make_planner

__all__ = ['METHODS', 'REGISTRY', 'Planner', 'make_planner']
