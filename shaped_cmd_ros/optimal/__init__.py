"""Shaped commands with excess terms, chosen by linear programming.

The square PIC and WIC designs (:func:`..design.design_shaped`) have as many basis terms
as conditions, so the command length tau alone fixes the shape. With more terms the
conditions leave a family of shapes, and a linear program picks one:
:func:`.minimum_time.minimum_time` (exact zeros, least peak) and :func:`.band.robust`
(a residual tolerance over a band of each mode). :mod:`.lp` is the exchange method that
both use.
"""

from .band import robust
from .minimum_time import minimum_time

__all__ = ['minimum_time', 'robust']
