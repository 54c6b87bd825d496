"""MPI helpers that are safe without MPI.

A run started as ``mpirun -n P daimyo run ...`` executes the same script on P
processes; the BO driver splits them into model groups
(:class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver`, option
``procs_per_model``), while everything around the driver (preparing the output
folder, writing ``run.json``, ``summary.json`` and plots, printing progress)
must happen once, on the root process. These helpers give that without making
MPI a requirement: they use OpenMDAO's MPI detection
(:data:`openmdao.utils.mpi.MPI`, which is None unless the process runs under an
MPI launcher with more than one process and mpi4py is installed), so a serial
run never imports mpi4py and every helper degrades to the one-process answer.

Typical use in a run script::

    from daimyo_mdao import mpi

    source = mpi.on_root(prepare_run_folder, folder, meta, resume)  # once, result to all
    prob = om.Problem(comm=mpi.default_comm())
    ...
    prob.setup(**mpi.setup_options())
    prob.run_driver()          # every rank: the driver distributes the evaluations
    if mpi.is_root():
        write_summary(...)     # once
    mpi.barrier()
"""

from __future__ import annotations

import time
import traceback
from importlib.util import find_spec
from typing import Any, Callable, TypeVar

from openmdao.utils.mpi import MPI, FakeComm
from openmdao.vectors.default_vector import DefaultVector

__all__ = ["ReplicatedOnlyVector", "RootError", "barrier", "bcast", "call_on_root",
           "default_comm", "is_root", "on_root", "self_comm", "setup_options", "sleep_until",
           "under_mpi", "wait_for_all", "world_comm", "world_rank", "world_size"]

T = TypeVar("T")


def world_comm() -> Any | None:
    """Return ``MPI.COMM_WORLD`` when running under MPI, else None."""
    return None if MPI is None else MPI.COMM_WORLD


def default_comm() -> Any:
    """Return the communicator a new top-level ``om.Problem`` should get.

    ``MPI.COMM_WORLD`` under MPI, else OpenMDAO's ``FakeComm``. ``om.Problem()`` without
    a ``comm`` imports mpi4py (and initialises MPI) whenever mpi4py is installed, even in a
    serial run; ``om.Problem(comm=default_comm())`` does not.
    """
    return FakeComm() if MPI is None else MPI.COMM_WORLD


def self_comm() -> Any:
    """Return a communicator of this process alone (``MPI.COMM_SELF``, or ``FakeComm``).

    For an ``om.Problem`` that only one rank builds and runs (e.g. a post-processing
    evaluation on the root): without it the problem would sit on ``COMM_WORLD`` and its
    setup wait for the other ranks.
    """
    return FakeComm() if MPI is None else MPI.COMM_SELF


class ReplicatedOnlyVector(DefaultVector):
    """Stand-in for ``PETScVector`` when petsc4py is not installed.

    ``Problem.setup`` refuses to run on several processes without a distributed vector
    class, even when no vector is ever distributed: with the BO driver's default
    ``procs_per_model=1`` every model lives on a one-process communicator and uses
    OpenMDAO's ``DefaultVector``; with ``procs_per_model > 1`` a model without
    distributed variables or parallel groups is replicated on its processes and uses
    ``DefaultVector`` too. Only a model that really needs distributed vectors would
    create one of these, and then gets a clear error instead of wrong transfers.
    """

    distributed = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise RuntimeError(
            "this model needs distributed vectors (distributed variables or a ParallelGroup "
            "across processes); install petsc4py, or run with procs_per_model=1")


def setup_options() -> dict[str, Any]:
    """Return the keyword arguments ``Problem.setup`` needs to run under MPI.

    Empty without MPI or when petsc4py is installed; else
    ``{"distributed_vector_class": ReplicatedOnlyVector}``.
    """
    if not under_mpi() or find_spec("petsc4py") is not None:
        return {}
    return {"distributed_vector_class": ReplicatedOnlyVector}


def under_mpi() -> bool:
    """Return True when this process is one of several MPI processes."""
    comm = world_comm()
    return comm is not None and comm.size > 1


def world_rank() -> int:
    """Return this process's rank in ``COMM_WORLD`` (0 without MPI)."""
    comm = world_comm()
    return 0 if comm is None else int(comm.rank)


def world_size() -> int:
    """Return the number of MPI processes (1 without MPI)."""
    comm = world_comm()
    return 1 if comm is None else int(comm.size)


def is_root() -> bool:
    """Return True on the process that writes files and prints (rank 0; always without MPI)."""
    return world_rank() == 0


def barrier() -> None:
    """Wait until every process gets here (no-op without MPI); see :func:`wait_for_all`."""
    wait_for_all(world_comm())


def wait_for_all(comm: Any, max_sleep: float = 0.05) -> None:
    """Barrier on ``comm`` that sleeps while it waits instead of spinning.

    MPI's blocking collectives busy-poll: a rank that waits for the others (the ranks
    idle while rank 0 plans the next batch, or those done first in a round of
    evaluations) keeps a core at 100 %, which slows down the ranks still working whenever
    the cores are shared (each rank's AVL worker process, other jobs). This polls a
    non-blocking barrier with a sleep doubling from 0.1 ms to ``max_sleep``.

    Parameters
    ----------
    comm : MPI.Comm, FakeComm or None
        The processes to synchronise; None or one process returns at once.
    max_sleep : float
        Longest sleep between two polls, s (the added latency is at most this).
    """
    if comm is None or comm.size == 1:
        return
    sleep_until(comm.Ibarrier().Test, max_sleep)


def sleep_until(ready: Callable[[], Any], max_sleep: float = 0.05) -> None:
    """Poll ``ready()`` until it is true, sleeping (0.1 ms doubling to ``max_sleep``) between.

    The waiting of :func:`wait_for_all` and of the rank pool's receives
    (:mod:`daimyo_mdao.mpi_pool`): a waiting rank must not keep a core busy.

    Parameters
    ----------
    ready : callable
        A non-blocking test (``request.Test``, ``comm.Iprobe``).
    max_sleep : float
        Longest sleep between two polls, s.
    """
    delay = 1e-4
    while not ready():
        time.sleep(delay)
        delay = min(2.0 * delay, max_sleep)


def bcast(obj: T, root: int = 0) -> T:
    """Return ``obj`` of process ``root`` on every process (``obj`` itself without MPI).

    Parameters
    ----------
    obj : object
        Any picklable object (only the root's value matters).
    root : int
        Rank whose object is sent.

    Returns
    -------
    object
        The root's object.
    """
    comm = world_comm()
    if comm is None or comm.size == 1:
        return obj
    return comm.bcast(obj, root=root)


class RootError(RuntimeError):
    """The root's result or exception in :func:`on_root` could not be sent to the others."""


def on_root(func: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Call ``func`` on the root process only and return its result on every process.

    An exception raised by ``func`` on the root is raised on every process (the root
    raises its own; the others a copy of it, or :class:`RootError` with its traceback
    when it does not pickle), so
    that e.g. a :class:`~daimyo_mdao.errors.BadInputError` stops all ranks the same way
    instead of leaving the others waiting. Without MPI this is just ``func(*args,
    **kwargs)``.

    Parameters
    ----------
    func : callable
        The work to do once (create a folder, write a file, read a file ...).
    *args, **kwargs
        Passed to ``func``.

    Returns
    -------
    object
        ``func``'s result (it must pickle under MPI).
    """
    return call_on_root(world_comm(), func, *args, **kwargs)


def call_on_root(comm: Any, func: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """:func:`on_root` on a given communicator (its rank 0 calls ``func``).

    Parameters
    ----------
    comm : MPI.Comm, FakeComm or None
        The processes that need the result; None or a one-process communicator
        just calls ``func``.
    func : callable
        The work to do once.
    *args, **kwargs
        Passed to ``func``.

    Returns
    -------
    object
        ``func``'s result.
    """
    if comm is None or comm.size == 1:
        return func(*args, **kwargs)
    if comm.rank != 0:
        wait_for_all(comm)  # sleep, not spin, while the root works
        ok, value = comm.bcast(None, root=0)
        if ok:
            return value
        raise value
    try:
        payload: tuple[bool, Any] = (True, func(*args, **kwargs))
    except Exception as exc:  # sent to every rank and raised there
        payload = (False, exc)
    wait_for_all(comm)
    try:
        comm.bcast(payload, root=0)
    except Exception as send_error:  # the result or the exception does not pickle
        what = "result" if payload[0] else "exception"
        text = traceback.format_exception(payload[1]) if not payload[0] else []
        err = RootError(f"{getattr(func, '__name__', func)!s} on rank 0: its {what} cannot be "
                        f"sent to the other ranks ({send_error}). {''.join(text)}")
        comm.bcast((False, err), root=0)
        if not payload[0]:
            raise payload[1]  # the root keeps its own exception
        raise err from send_error
    if payload[0]:
        return payload[1]
    raise payload[1]
