"""Running evaluation episodes as Ray tasks (``evaluate.py --backend ray``).

Ray is an optional dependency (``pip install -e ".[ray]"``): it is imported only inside these
functions, so importing :mod:`policies.evaluation` (or this module) does not load it.

:func:`connect` attaches to Ray: the instance already initialised in this process (a test's,
a notebook's), else ``ray.init(address=...)``: a new local instance by default, a running
cluster with ``--ray-address`` (``auto``, ``HOST:6379`` or ``ray://HOST:10001``; without it,
Ray's own ``RAY_ADDRESS`` variable applies). :func:`as_completed` runs one task per job and
yields the results as they finish; the caller (:func:`policies.evaluation.cli.run`) puts
them back into job order, so the outputs equal those of ``--workers 1``.

On a cluster every node needs rs-gym installed (see ``docs/ray/cluster.yaml``), and an
``sb3:RUN_DIR`` policy is loaded on the node running the episode: the run folder must be at
the same path there (a shared filesystem), as a relative path is taken from the driver's
working directory only on the local machine.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Generator, Iterator, Sequence
from typing import Any, TypeVar

__all__ = [
    "RAY_MISSING",
    "TASK_RETRIES",
    "ClusterLost",
    "as_completed",
    "check_address",
    "connect",
    "require_ray",
]

J = TypeVar("J")
R = TypeVar("R")

#: The message when Ray is not installed.
RAY_MISSING = 'Ray is not installed; install the extra: pip install "rs-gym[ray]" (or -e ".[ray]")'

# Seconds between two checks for finished tasks: a signal is handled within this time.
_POLL_S = 0.2
#: Times Ray runs a task again whose worker or node died (an episode is a pure function of
#: its spec and writes nothing on the node, so a retry gives the same result).
TASK_RETRIES = 3


class ClusterLost(ConnectionError):
    """Ray lost the cluster (or a task, past its retries): no more results will come.

    Attributes:
        finished: How many results had been yielded before.
    """

    def __init__(self, message: str, finished: int) -> None:
        super().__init__(message)
        self.finished = finished


def require_ray() -> None:
    """Check that Ray (with Tune) can be imported, without importing it.

    Raises:
        ModuleNotFoundError: If it cannot, with :data:`RAY_MISSING` as the message.
    """
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ModuleNotFoundError(RAY_MISSING)


def check_address(address: str, timeout: float = 5.0) -> None:
    """Check that a Ray address can be reached, quickly (Ray itself retries for minutes).

    ``auto`` (and ``local``) are left to Ray, which fails at once without a cluster;
    ``HOST:PORT`` and ``ray://HOST:PORT`` get a TCP connection attempt.

    Args:
        address: The value of ``--ray-address``.
        timeout: Seconds to wait for the connection.

    Raises:
        ValueError: If it is not ``HOST:PORT`` or nothing answers there, naming
            ``--ray-address``.

    Examples:
        >>> check_address("auto")
        >>> check_address("no-port")
        Traceback (most recent call last):
        ...
        ValueError: --ray-address no-port: not auto, HOST:PORT or ray://HOST:PORT
    """
    import socket

    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--ray-address {address}: not auto, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ValueError(
            f"--ray-address {address}: no Ray cluster answers there ({exc.strerror or exc});"
            " is it started (ray start --head, or ray up docs/ray/cluster.yaml)?"
        ) from None


@contextlib.contextmanager
def connect(address: str | None = None, **init_kwargs: Any) -> Iterator[dict[str, float]]:
    """Attach to Ray for the duration of the block.

    An instance already initialised in this process is used as it is (and left running);
    otherwise ``ray.init(address=address, **init_kwargs)`` starts a local instance (no
    address) or connects to a cluster, and ``ray.shutdown()`` follows on exit.

    Args:
        address: The cluster's address (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``), or None
            for a local instance (or the one named by ``RAY_ADDRESS``).
        **init_kwargs: More arguments of ``ray.init`` (e.g. ``num_cpus`` for a local one).

    Yields:
        The cluster's resources (``ray.cluster_resources()``, e.g. ``{"CPU": 2.0, ...}``).

    Raises:
        ModuleNotFoundError: If Ray is not installed (:data:`RAY_MISSING`).
        ConnectionError: If there is no cluster at ``address``, naming ``--ray-address``.
    """
    require_ray()
    import ray

    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, **init_kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConnectionError(
                f"--ray-address {address}: cannot connect to Ray ({reason})"
            ) from None
    try:
        yield dict(ray.cluster_resources())
    finally:
        if started:
            ray.shutdown()


def as_completed(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    *,
    num_cpus: float = 1,
    stop: Callable[[], bool] | None = None,
) -> Generator[tuple[int, R], None, None]:
    """Run ``fn(job)`` as one Ray task per job; yield ``(index, result)`` as each finishes.

    Must run inside :func:`connect`. ``fn`` must be importable by the workers (a module-level
    function). Results come in the order the tasks finish, not in job order. When ``stop()``
    turns true (checked every 0.2 s), or the iterator is closed early, the tasks not yet
    finished are cancelled, their workers killed. A signal handler should set a flag for
    ``stop`` rather than raise: an exception raised inside Ray's C++ wait surfaces as a
    ``SystemError``.

    Args:
        fn: The task.
        jobs: Its arguments, one task each.
        num_cpus: CPUs Ray reserves per task.
        stop: Stop early when it returns True.

    Yields:
        The job's index in ``jobs`` and ``fn``'s result.

    A task whose worker or node dies is run again, up to :data:`TASK_RETRIES` times (an
    exception raised by ``fn`` itself is not retried).

    Raises:
        Exception: The first exception raised by a task (Ray re-raises it here as an
            instance of the task's exception class), after cancelling the other tasks.
        ClusterLost: If Ray lost the cluster (the driver's connection, the head node) or a
            task past its retries; the results yielded before stay valid.
    """
    import ray

    remote = ray.remote(num_cpus=num_cpus, max_retries=TASK_RETRIES, retry_exceptions=False)(fn)
    finished = 0
    try:
        index_of = {remote.remote(job): k for k, job in enumerate(jobs)}
    except (ray.exceptions.RayError, ConnectionError) as exc:
        raise _lost(exc, finished) from exc
    pending = list(index_of)
    try:
        while pending and not (stop is not None and stop()):
            try:
                done, pending = ray.wait(pending, num_returns=len(pending), timeout=_POLL_S)
                results = [(index_of[ref], ray.get(ref)) for ref in done]
            except ray.exceptions.RayTaskError:
                raise  # the task's own exception
            except (ray.exceptions.RayError, ConnectionError) as exc:
                raise _lost(exc, finished) from exc
            for item in results:
                finished += 1
                yield item
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):  # the cluster may be gone
                ray.cancel(ref, force=True)


def _lost(exc: BaseException, finished: int) -> ClusterLost:
    """The :class:`ClusterLost` of a Ray system error."""
    lines = str(exc).strip().splitlines()
    reason = f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__
    return ClusterLost(
        f"Ray lost the cluster or a task past its {TASK_RETRIES} retries ({reason})", finished
    )
