"""Progress bars, drawn by ``tqdm.auto``: a widget in a notebook, one line redrawn in a terminal.

One class serves the command line (a run's fraction done) and :func:`flexarm.run_batch` /
:func:`flexarm.sweep` (finished runs). Library messages go to ``logging.getLogger("flexarm")``.
"""
from __future__ import annotations

import logging
import sys
import threading
from typing import Any, Optional


#: The package's logger: library code reports through it (the command line prints on its own).
logger = logging.getLogger("flexarm")


class Bar:
    """A progress bar called with the fraction done, in [0, 1]; closes itself at 1.

    ``total`` and ``unit`` label the count shown (e.g. 16 "runs"; without a unit, percent only).
    ``enabled=None`` draws only when the stream is a terminal (or in a notebook); ``leave=False``
    erases the line when done. At most 10 redraws a second; callable from several threads.
    """

    def __init__(self, label: str, total: float = 1.0, unit: Optional[str] = None, stream: Any = None,
                 enabled: Optional[bool] = True, leave: bool = True) -> None:
        self.total = float(total)
        self._lock = threading.Lock()
        counted = f" {{n:.0f}}/{{total:.0f}} {unit}" if unit else ""
        from tqdm.auto import tqdm  # on first use: it costs 0.1 s of import (asyncio, importlib.metadata)

        self._bar = tqdm(total=self.total, desc=label, file=stream if stream is not None else sys.stderr,
                         disable=None if enabled is None else not enabled, leave=leave, mininterval=0.1,
                         bar_format="{desc} {percentage:3.0f}%|{bar:25}|" + counted + " {elapsed}<{remaining}",
                         dynamic_ncols=False, ncols=100)
        self._done = 0.0
        self.closed = False

    def __call__(self, fraction: float) -> None:
        with self._lock:
            if self.closed:
                return
            value = max(0.0, min(1.0, float(fraction))) * self.total
            if value > self._done:
                self._bar.update(value - self._done)
                self._done = value
            if fraction >= 1.0:
                self._close()

    def _close(self) -> None:
        if not self.closed:
            self._bar.close()
            self.closed = True

    def close(self) -> None:
        """End the bar (once), e.g. when the work stops early."""
        with self._lock:
            self._close()


def interruptible(fn: Any, *args: Any, poll: float = 0.1) -> Any:
    """``fn(*args)``, with Ctrl-C acted on within ``poll`` seconds even while ``fn`` is a long computation in
    compiled code (a dense LAPACK eigenproblem, which releases the GIL but returns to Python only at its
    end): it runs in a worker thread while the calling (main) thread waits in short joins, so the
    KeyboardInterrupt reaches the caller at once; the worker is abandoned then (a daemon thread). Off the
    main thread, which receives no signals, ``fn`` is simply called."""
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    result: dict = {}

    def work() -> None:
        try:
            result["value"] = fn(*args)
        except BaseException as err:  # handed to the caller
            result["error"] = err

    worker = threading.Thread(target=work, daemon=True, name="flexarm-interruptible")
    worker.start()
    while worker.is_alive():
        worker.join(poll)
    if "error" in result:
        raise result["error"]
    return result["value"]
