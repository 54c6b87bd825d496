"""The rank pool under ``mpirun -n 2`` (or serially): which rank ran each task, and errors.

Rank 0 plans with :func:`~daimyo_mdao.mpi_pool.call_on_root_with_helpers`; its ``func``
maps tasks over the pool: picklable ones (the last goes to rank 1), an unpicklable one
(a lambda: computed on rank 0), and one that raises on rank 1. Every rank writes what it
received (``--result`` with the rank appended) as JSON.
"""

import argparse
import json

from daimyo_mdao.mpi import world_comm
from daimyo_mdao.mpi_pool import call_on_root_with_helpers


def rank_of(item):
    """The item and the MPI rank that computed it."""
    comm = world_comm()
    return [item, 0 if comm is None else int(comm.rank)]


def fails_on_helper(item):
    comm = world_comm()
    if comm is not None and comm.rank != 0:
        raise ValueError(f"task {item} failed on rank {comm.rank}")
    return item


def plan(tag, pool=None):
    out = {"tag": tag, "pooled": pool is not None}
    run = pool.map if pool is not None else (lambda fn, items: [fn(i) for i in items])
    out["ranks"] = run(rank_of, [10, 11, 12])
    out["lambda"] = run(lambda x: [x, "here"], [1, 2])
    try:
        run(fails_on_helper, [1, 2])
        out["error"] = None
    except ValueError as exc:
        out["error"] = str(exc)
    out["after_error"] = run(rank_of, [20, 21])
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--result", required=True)
    args = p.parse_args()
    comm = world_comm()
    first = call_on_root_with_helpers(comm, plan, "first")
    second = call_on_root_with_helpers(comm, plan, "second")   # the pool serves again
    rank = 0 if comm is None else int(comm.rank)
    with open(f"{args.result}.{rank}", "w") as f:
        json.dump([first, second], f)


if __name__ == "__main__":
    main()
