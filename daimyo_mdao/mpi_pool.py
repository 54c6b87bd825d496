"""Work for the waiting ranks while rank 0 plans: independent tasks handed out over MPI.

Under MPI the outer BO's planning runs on rank 0 (:func:`~daimyo_mdao.mpi.call_on_root`)
while the other ranks wait for its proposals. Part of that planning is independent
work: one surrogate fit per objective and constraint and the failure classifier's fit.
:func:`call_on_root_with_helpers` lets rank 0 hand such tasks to the waiting ranks
(:meth:`RankPool.map`) and compute the rest itself in the meantime; the other ranks
serve tasks until rank 0 is done, then receive its result as with ``call_on_root``.

A task's result is the same object, bit for bit, wherever it is computed: the same code
and libraries on the same data, and the caller keeps every rank under the same thread
limits (the BO driver's ``blas_limit`` is entered on every rank). A task that cannot be
pickled runs on rank 0; an exception in a task is raised on rank 0 as if it had run
there, and every outstanding result is received before it propagates (no rank is left
blocked in a send).
"""

from __future__ import annotations

import pickle
from typing import Any, Callable, Sequence, TypeVar

from daimyo_mdao.mpi import call_on_root, sleep_until

__all__ = ["RankPool", "call_on_root_with_helpers"]

T = TypeVar("T")

#: Message tags of the pool (distinct from OpenMDAO's and the driver's dealing).
TAG_TASK, TAG_RESULT = 7101, 7102


def _recv(comm: Any, source: int, tag: int) -> Any:
    """Receive from ``source``, sleeping rather than spinning while nothing has arrived."""
    sleep_until(lambda: comm.Iprobe(source=source, tag=tag), max_sleep=0.02)
    return comm.recv(source=source, tag=tag)


class RankPool:
    """Independent tasks of rank 0 run on the other ranks of a communicator.

    Parameters
    ----------
    comm : MPI.Comm
        The communicator whose rank 0 owns the pool; ranks ``1 .. size - 1`` serve.
    """

    def __init__(self, comm: Any):
        self.comm = comm
        self.helpers = list(range(1, int(comm.size)))

    def map(self, fn: Callable[[Any], T], items: Sequence[Any]) -> list[T]:
        """Return ``[fn(item) for item in items]``, some of them computed by other ranks.

        The last items go to the helpers, one each (the caller orders its tasks so that
        the largest come last); rank 0 computes the others meanwhile.

        Parameters
        ----------
        fn : callable
            A picklable function of one argument (a module-level function).
        items : sequence
            Its arguments.

        Returns
        -------
        list
            The results in the order of ``items``.
        """
        items = list(items)
        n_remote = min(len(self.helpers), len(items) - 1)
        remote: dict[int, int] = {}
        for helper, i in zip(self.helpers, range(len(items) - 1, len(items) - 1 - n_remote,
                                                 -1)):
            try:
                task = pickle.dumps((fn, items[i]), protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:              # not picklable: computed here
                continue
            self.comm.send(("task", task), dest=helper, tag=TAG_TASK)
            remote[i] = helper
        out: list[Any] = [None] * len(items)
        try:
            for i, item in enumerate(items):
                if i not in remote:
                    out[i] = fn(item)
        finally:                           # collect every result, also after an error here
            failures = []
            for i, helper in remote.items():
                ok, value = _recv(self.comm, helper, TAG_RESULT)
                if ok:
                    out[i] = value
                else:
                    failures.append(value)
        if failures:
            raise failures[0]
        return out

    def close(self) -> None:
        """Release the helpers (they go on to receive rank 0's result)."""
        for helper in self.helpers:
            self.comm.send(("done", None), dest=helper, tag=TAG_TASK)


def _serve(comm: Any) -> None:
    """Run rank 0's tasks on this rank until it is done."""
    while True:
        kind, task = _recv(comm, 0, TAG_TASK)
        if kind == "done":
            return
        try:
            fn, item = pickle.loads(task)
            reply: tuple[bool, Any] = (True, fn(item))
        except Exception as exc:           # raised on rank 0
            reply = (False, exc)
        try:
            comm.send(reply, dest=0, tag=TAG_RESULT)
        except Exception as send_error:    # the result or the exception does not pickle
            comm.send((False, RuntimeError(f"a task on rank {comm.rank}: its result cannot "
                                           f"be sent to rank 0 ({send_error})")),
                      dest=0, tag=TAG_RESULT)


def _with_pool(comm: Any, func: Callable[..., T], args: tuple, kwargs: dict) -> T:
    pool = RankPool(comm)
    try:
        return func(*args, pool=pool, **kwargs)
    finally:
        pool.close()


def call_on_root_with_helpers(comm: Any, func: Callable[..., T], *args: Any,
                              **kwargs: Any) -> T:
    """:func:`~daimyo_mdao.mpi.call_on_root`, the other ranks serving ``func``'s tasks.

    ``func`` is called on rank 0 with the keyword ``pool``: a :class:`RankPool`, or None
    without MPI (or on one process), when it must do its tasks itself.

    Parameters
    ----------
    comm : MPI.Comm, FakeComm or None
        The processes that need the result.
    func : callable
        The work to do once; it takes ``pool=``.
    *args, **kwargs
        Passed to ``func``.

    Returns
    -------
    object
        ``func``'s result, on every rank.
    """
    if comm is None or int(comm.size) == 1:
        return func(*args, pool=None, **kwargs)
    if comm.rank != 0:
        _serve(comm)
        return call_on_root(comm, func)    # receives rank 0's result (func is not called)
    return call_on_root(comm, _with_pool, comm, func, args, kwargs)
