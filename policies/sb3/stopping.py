"""Stopping a training run: a stop request, signal handlers that set it, the exception.

:func:`stop_on_signals` turns SIGINT/SIGTERM into a :class:`StopRequest`; the training's
:class:`~policies.sb3.callbacks.StopCallback` ends ``learn`` when it is set, the run saves a
checkpoint and raises :class:`TrainingInterrupted` (exit status ``128 + signal number``).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = ["StopRequest", "TrainingInterrupted", "resume_command", "stop_on_signals"]


def resume_command(run_dir: Path | str) -> str:
    """Return the command that resumes ``run_dir``, as the user started training.

    ``rs-gym-train --resume RUN`` under the console script, else ``python train.py --resume
    RUN`` (a checkout's ``train.py``, or anything else).
    """
    program = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    if program.startswith("rs-gym-train"):
        return f"rs-gym-train --resume {run_dir}"
    return f"python train.py --resume {run_dir}"


class StopRequest:
    """A request to stop training at the next environment step (thread- and signal-safe).

    :func:`stop_on_signals` sets it from SIGINT/SIGTERM handlers; anything else may call
    :meth:`set`. :class:`StopCallback` ends ``learn`` when it is set.

    Examples:
        >>> stop = StopRequest()
        >>> stop.requested
        False
        >>> stop.set(signal.SIGTERM)
        >>> stop.requested, stop.name, stop.exit_code
        (True, 'SIGTERM', 143)
    """

    def __init__(self) -> None:
        # a plain flag, no lock: a handler interrupting a handler must not wait for it
        self._requested = False
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        """Whether a stop was requested."""
        return self._requested

    @property
    def name(self) -> str:
        """The signal's name (``SIGINT``, ``SIGTERM``), ``stop`` without a signal."""
        return signal.Signals(self.signum).name if self.signum is not None else "stop"

    @property
    def exit_code(self) -> int:
        """The conventional exit status: ``128 + signal number`` (130, 143); 130 without one."""
        return 128 + (self.signum if self.signum is not None else signal.SIGINT)

    def set(self, signum: int | None = None) -> None:
        """Request the stop (``signum``: the signal that asked for it, if any)."""
        if signum is not None:
            self.signum = int(signum)
        self._requested = True


@contextlib.contextmanager
def stop_on_signals(
    signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[StopRequest]:
    """Turn the signals into a :class:`StopRequest` for the duration of the block.

    The first signal sets the request (training saves and stops at its next step); a second
    one raises ``KeyboardInterrupt`` at once (``_learn`` still saves a checkpoint). The
    previous handlers come back on exit. Outside the main thread (where Python cannot set
    handlers) the request is only set by hand.

    Yields:
        The request, to pass to :func:`train` or :func:`resume`.
    """
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: Any) -> None:
        if stop.requested:
            stop.signum = signum
            raise KeyboardInterrupt
        stop.set(signum)

    previous = {signum: signal.signal(signum, handler) for signum in signals}
    try:
        yield stop
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


class TrainingInterrupted(Exception):
    """Training was stopped by a :class:`StopRequest` before the run reached its timesteps.

    Attributes:
        run_dir: The run folder (None if stopped before it was created: nothing to resume).
        saved: The checkpoint written (None if nothing was).
        timesteps: The step count saved.
        total: The run's total timesteps.
        signum: The signal that asked for the stop (None if none did).
        exit_code: 130 for SIGINT, 143 for SIGTERM (``128 + signum``).
    """

    def __init__(
        self,
        stop: StopRequest,
        run_dir: Path | None,
        saved: Path | None = None,
        timesteps: int = 0,
        total: int = 0,
    ) -> None:
        self.run_dir = run_dir
        self.saved = saved
        self.timesteps = timesteps
        self.total = total
        self.signum = stop.signum
        self.exit_code = stop.exit_code
        if run_dir is None or saved is None:
            message = f"{stop.name}: stopped before the run folder held a model; nothing to resume"
        else:
            message = (
                f"{stop.name}: saved {saved} at {timesteps} of {total} timesteps;"
                f" continue with `{resume_command(run_dir)}`"
            )
        super().__init__(message)
