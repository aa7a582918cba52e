"""Coalescing: run a function on the latest submitted value only, one run at a time.

A slider being dragged sends a value per mouse move, faster than a 60 s slew can be simulated.
Queuing them would make the page lag further and further behind the hand; dropping all but the
newest keeps it one run behind at most. :class:`Coalescer` holds a single pending slot: a new
value replaces the pending one (never a queue), and one worker thread runs the function on the
pending value whenever it is free. The engine's kernels release the GIL (``nogil=True``), so
the web server's event loop keeps receiving messages while a run is in flight.
"""

from __future__ import annotations

import logging
import threading

__all__ = ["Coalescer"]

_EMPTY = object()
log = logging.getLogger("flexslew.explore")


class Coalescer:
    """Run ``fn(value)`` in a worker thread on the newest submitted value.

    Parameters
    ----------
    fn : callable(value) -> result
    on_done : callable(seq, value, result, error)
        Called in the worker thread after each run, with the submission number ``seq`` of the
        value, and either the result (``error`` None) or the exception raised.
    name : str
        Name of the worker thread.
    first_seq : int, default 1
        Number of the first submission (then one more per submission).

    Attributes
    ----------
    submitted, runs, dropped : int
        Values submitted, runs made, values replaced before they were run.
    """

    def __init__(self, fn, on_done, *, name: str = "flexslew-coalescer", first_seq: int = 1):
        self._fn = fn
        self._on_done = on_done
        self._cond = threading.Condition()
        self._pending = _EMPTY
        self._seq = int(first_seq) - 1
        self._busy = False
        self._closed = False
        self.submitted = 0
        self.runs = 0
        self.dropped = 0
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def submit(self, value) -> int:
        """Make ``value`` the next one to run (replacing any pending value); its number."""
        with self._cond:
            if self._closed:
                raise RuntimeError("Coalescer.submit after close()")
            if self._pending is not _EMPTY:
                self.dropped += 1
            self.submitted += 1
            self._seq += 1
            self._pending = (self._seq, value)
            self._cond.notify()
            return self._seq

    def idle(self) -> bool:
        """Nothing pending and nothing running."""
        with self._cond:
            return self._pending is _EMPTY and not self._busy

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until idle (True) or ``timeout`` seconds pass (False)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._closed or (self._pending is _EMPTY
                                                                  and not self._busy), timeout)

    def close(self, timeout: float | None = 5.0) -> None:
        """Drop any pending value, let a running one finish, stop the worker."""
        with self._cond:
            self._closed = True
            self._pending = _EMPTY
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _work(self):
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._pending is not _EMPTY)
                if self._closed:
                    return
                (seq, value), self._pending = self._pending, _EMPTY
                self._busy = True
            result, error = None, None
            try:
                result = self._fn(value)
            except Exception as exc:        # reported to on_done: the worker must live on
                error = exc
            try:
                self._on_done(seq, value, result, error)
            except Exception:               # a failing callback must not stop the worker
                log.exception("Coalescer on_done failed")
            finally:
                with self._cond:
                    self.runs += 1
                    self._busy = False
                    self._cond.notify_all()
