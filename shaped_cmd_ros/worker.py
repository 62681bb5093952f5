"""Designs in a process of their own, so that no design holds up a setpoint stream.

A design is pure Python and numpy, scipy's HiGHS among it, and some of it holds the
interpreter's lock for long stretches: on a thread it would stall a stream thread of the
same process (2.1 s for a 1000 s command length, before this). In a worker process it
cannot. The worker is started by ``forkserver``, never by ``fork``: forking a process
that runs the middleware's threads is unsafe.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import threading

from .design import DesignError
from .planners import make_planner

#: Longest design [s] before it is abandoned (the worker is then replaced).
DESIGN_TIMEOUT = 60.0
#: How often a waiting caller looks at its cancel event [s].
POLL = 0.05


class DesignWorker:
    """Runs a design (:func:`~shaped_cmd_ros.planners.make_planner`) in a worker process.

    Parameters
    ----------
    cancel : threading.Event, optional
        When set, a waiting :meth:`design` gives up at once (a signal during a design).

    """

    def __init__(self, cancel: threading.Event | None = None):
        self.cancel = cancel or threading.Event()
        self._context = multiprocessing.get_context('forkserver')
        self._pool = None

    def _executor(self):
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=1, mp_context=self._context)
        return self._pool

    def design(self, cfg, timeout: float = DESIGN_TIMEOUT, build=make_planner):
        """Return ``build(cfg)``, designed in the worker process.

        ``build`` is a module-level function (it is sent to the worker by name):
        ``make_planner`` for one axis, :func:`shaped_cmd_ros.planners.xy.from_config` for
        two.

        Raises
        ------
        DesignError
            The design's own refusal, a design longer than ``timeout`` [s], a worker that
            died, or a cancel.

        """
        future = self._executor().submit(build, cfg)
        waited = 0.0
        while True:
            try:
                return future.result(timeout=POLL)
            except concurrent.futures.TimeoutError:
                waited += POLL
            except concurrent.futures.process.BrokenProcessPool:
                self._replace()
                raise DesignError('the design process died; try again') from None
            if self.cancel.is_set():
                self._replace()
                raise DesignError('design cancelled (shutting down)')
            if waited >= timeout:
                self._replace()
                raise DesignError(f'the design took longer than {timeout:g} s: refused')

    def _replace(self) -> None:
        """End the worker (a running design cannot be cancelled otherwise)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # The executor has no public way to stop a running task: end its process.
        for process in list((pool._processes or {}).values()):
            process.kill()
        pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """End the worker process."""
        self._replace()
