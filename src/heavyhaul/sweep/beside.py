"""A second pass of a sweep in another process, beside the first.

A continued sweep (``seed="continue"``) runs its points one after another, on one core;
its half-step check is a second such pass, independent of the first once its steps
are known. :class:`Beside` runs that pass in a fresh process (``spawn``: the same
compiled kernels, loaded from the disk cache, so the same bits) while the first runs
here, and hands its result over when the first is done.
"""

from __future__ import annotations

import multiprocessing
import signal
import warnings


def _child(conn, fn, args, kwargs):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the first pass's to handle
    from ..errors import recorded_warnings

    try:
        with recorded_warnings() as caught:
            out = fn(*args, progress=lambda done, n: conn.send(("progress", done, n)),
                     **kwargs)
        conn.send(("ok", out, [(w.category, str(w.message)) for w in caught]))
    except BaseException as exc:  # noqa: BLE001 - reported, the caller reruns here
        conn.send(("error", repr(exc), []))
    finally:
        conn.close()


class Beside:
    """``fn(*args, progress=..., **kwargs)`` started in another process (its progress
    calls come back); ``key`` names what it was started for (the steps it runs), which
    :meth:`result` is asked for again."""

    def __init__(self, fn, args, kwargs, key):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(child, fn, args, kwargs), daemon=True)
        self._proc.start()
        child.close()
        self.key = key

    def result(self, key, progress=None):
        """Its result if it ran for ``key`` (its warnings warned here, its progress so far
        and to its end given to ``progress(done, total)``), else None (it is stopped; so
        too when it failed: the caller runs the pass itself)."""
        if key != self.key:
            self.cancel()
            return None
        try:
            while (msg := self._conn.recv())[0] == "progress":
                if progress is not None:
                    progress(msg[1], msg[2])
            status, out, said = msg
        except (EOFError, OSError):
            status, out, said = "error", "the process ended without a result", []
        self._proc.join()
        if status != "ok":
            return None
        for category, message in said:
            warnings.warn(message, category, stacklevel=3)
        return out

    def cancel(self):
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._conn.close()
