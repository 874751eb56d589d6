"""Running long geometry stages off the GUI thread, with progress and Cancel.

A job is a function ``fn(progress) -> result`` where ``progress`` is a
:data:`geometry.types.ProgressFn`; geometry functions take one and report ``(fraction, message)``.
Cancel works the geometry package's way: the next ``progress`` call raises
:class:`geometry.errors.CancelledError` inside the job, and since stage functions are pure, nothing
has changed.

The job thread makes no Qt call at all: it puts progress and its outcome on a queue that a timer
on the GUI thread drains.  So only the GUI thread touches Qt, the document and the plotter: the
``on_success`` callback is where a controller pushes its undo command, and a failed or cancelled
job never reaches it.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QObject, QTimer, Signal
from PySide6.QtWidgets import QWidget

from geometry.errors import CancelledError, DualPoseError
from geometry.types import ProgressFn
from widgets.progress_dialog import ProgressDialog

logger = logging.getLogger(__name__)

#: Minimum time between two progress signals (the job may report far more often).
PROGRESS_INTERVAL_S = 0.05
#: How often the GUI thread looks at the job's queue.
POLL_MS = 15
#: Dialog steps: QProgressDialog takes integers.
_STEPS = 1000


_native_ready = False


def prepare_native_libraries() -> None:
    """Load pymeshlab and its plugins on the GUI thread, once, before any job runs.

    pymeshlab loads its bundled plugin libraries (gnutls, tasn1, ...) when the first MeshSet is
    made.  Done first in a worker thread, under Qt's xcb platform, their exit-time finalizers
    corrupted the heap ("malloc_consolidate(): unaligned fastbin chunk detected" at exit in most
    runs here); loaded on the main thread they do not.
    """
    global _native_ready
    if _native_ready:
        return
    _native_ready = True
    try:
        import pymeshlab
    except ImportError:  # pragma: no cover - a dependency, but the GUI can live without it
        return
    pymeshlab.MeshSet()


class Worker(QObject):
    """One background job.

    Parameters
    ----------
    fn : callable
        ``fn(progress) -> result``, run in a worker thread.  It must not touch Qt widgets, the
        plotter or the document.
    name : str
        For logs and the thread's name.

    Signals
    -------
    progressed(float, str)
        Fraction done in [0, 1] and a message (throttled to one every 50 ms).
    succeeded(object)
        The job's result.
    failed(str)
        The message of the :class:`DualPoseError` it raised (or of an unexpected error).
    cancelled()
        The job stopped at a progress call after :meth:`cancel`.
    finished()
        After any of the three above; the thread has ended.
    """

    progressed = Signal(float, str)
    succeeded = Signal(object)
    failed = Signal(str)
    cancelled = Signal()
    finished = Signal()

    def __init__(
        self, fn: Callable[[ProgressFn], Any], *, name: str = "job", parent: QObject | None = None
    ) -> None:
        super().__init__(parent)
        self._fn = fn
        self.name = name
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_emit = 0.0
        self.outcome: str | None = None  # "succeeded" | "failed" | "cancelled"
        self.result: Any = None
        self.error: str | None = None
        self._queue: queue.SimpleQueue[tuple[str, Any, Any]] = queue.SimpleQueue()
        self._poll = QTimer(self)
        self._poll.setInterval(POLL_MS)
        self._poll.timeout.connect(self._drain)

    @property
    def running(self) -> bool:
        return self._thread is not None and self.outcome is None

    def start(self) -> Worker:
        if self._thread is not None:
            raise RuntimeError(f"worker {self.name!r} was already started")
        prepare_native_libraries()
        self._thread = threading.Thread(target=self._run, name=f"dualpose-{self.name}",
                                        daemon=True)
        self._thread.start()
        self._poll.start()
        return self

    def cancel(self) -> None:
        """Ask the job to stop at its next progress report."""
        if not self._cancel.is_set():
            logger.info("cancelling %s", self.name)
        self._cancel.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Join the thread (the outcome signals still need the event loop); True if it ended."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    # -- worker thread ---------------------------------------------------------------------------
    def _progress(self, fraction: float, message: str = "") -> None:
        if self._cancel.is_set():
            raise CancelledError(f"{self.name} was cancelled; nothing was changed")
        now = time.monotonic()
        if now - self._last_emit >= PROGRESS_INTERVAL_S or fraction >= 1.0:
            self._last_emit = now
            self._queue.put(("progress", float(min(max(fraction, 0.0), 1.0)), str(message)))

    def _run(self) -> None:
        t0 = time.perf_counter()
        try:
            self._progress(0.0, "")
            result = self._fn(self._progress)
        except CancelledError as exc:
            self._queue.put(("done", "cancelled", str(exc)))
        except DualPoseError as exc:
            self._queue.put(("done", "failed", str(exc)))
        except Exception as exc:  # a bug, not a user error: keep the app alive, log it all
            logger.exception("%s failed unexpectedly", self.name)
            msg = f"{self.name} failed unexpectedly: {exc!r} (see the log)"
            self._queue.put(("done", "failed", msg))
        else:
            logger.info("%s done in %.2f s", self.name, time.perf_counter() - t0)
            self._queue.put(("done", "succeeded", result))

    # -- GUI thread ------------------------------------------------------------------------------
    def _drain(self) -> None:
        while True:
            try:
                kind, a, b = self._queue.get_nowait()
            except queue.Empty:
                return
            if kind == "progress":
                self.progressed.emit(a, b)
            else:
                self._poll.stop()
                self._on_done(a, b)
                return

    def _on_done(self, outcome: str, payload: object) -> None:
        if self._thread is not None:
            self._thread.join()
        if outcome == "succeeded" and self._cancel.is_set():
            # the job never reported progress after Cancel: drop its result all the same
            outcome, payload = "cancelled", f"{self.name} was cancelled; nothing was changed"
        self.outcome = outcome
        if outcome == "succeeded":
            self.result = payload
            self.succeeded.emit(payload)
        elif outcome == "cancelled":
            self.error = str(payload)
            self.cancelled.emit()
        else:
            self.error = str(payload)
            self.failed.emit(self.error)
        self.finished.emit()


def run_with_progress(
    parent: QWidget,
    title: str,
    fn: Callable[[ProgressFn], Any],
    *,
    on_success: Callable[[Any], None],
    on_error: Callable[[str], None] | None = None,
    min_duration_ms: int = 300,
    busy: bool = False,
) -> Worker:
    """Run ``fn`` in the background with a window-modal progress dialog that has Cancel
    (:class:`widgets.progress_dialog.ProgressDialog`: its button or Esc, never Enter).

    ``on_success(result)`` runs on the GUI thread (push the undo command there); ``on_error``
    gets a failure's message (cancelling is not an error and calls neither).  The dialog appears
    only if the job takes longer than ``min_duration_ms``; ``busy`` shows an indeterminate bar
    (for jobs that report no progress).
    """
    dialog = ProgressDialog(title, 0 if busy else _STEPS, parent, min_duration_ms=min_duration_ms)
    dialog.setValue(0)
    worker = Worker(fn, name=title, parent=parent)
    worker.dialog = dialog  # type: ignore[attr-defined]

    def on_progress(fraction: float, message: str) -> None:
        if not busy:
            dialog.setValue(round(fraction * _STEPS))
        if message:
            dialog.setLabelText(f"{title}: {message}")

    def on_finished() -> None:
        dialog.canceled.disconnect(worker.cancel)
        dialog.close()
        dialog.deleteLater()

    worker.progressed.connect(on_progress)
    dialog.canceled.connect(worker.cancel)
    worker.succeeded.connect(on_success)
    if on_error is not None:
        worker.failed.connect(on_error)
    worker.finished.connect(on_finished)
    return worker.start()
