"""Persistent worker subprocesses with a per-call timeout.

Some analyses run native code that may hang forever or stop the whole process
(AVL inside OptVL is one: a degenerate panel makes its Fortran loop, some
inputs make it call ``STOP``). :class:`PersistentWorker` runs such calls in a
child process that lives across calls, so per-process state (one AVL solver,
loaded once) is kept between them, and it guards every call with a timeout:

* a call that does not answer within its timeout kills the child and raises
  :class:`WorkerTimeout`;
* a child that dies during a call (segfault, Fortran ``STOP``, ``os._exit``)
  raises :class:`WorkerCrashed`;
* an exception raised by the called function is sent back and re-raised in
  the parent as itself (when it can be pickled, else as
  :class:`WorkerTaskError`), with the child's traceback attached as a note.

After a timeout or crash the next call starts a fresh child, so a failing
design never takes the run down with it; the caller turns
:class:`WorkerFailure` into ``om.AnalysisError`` for that design.

The child is a fresh interpreter (``python -c``, so, unlike
``multiprocessing``'s spawn method, it never re-imports the caller's
``__main__``) that imports only what the called functions need, with the
parent's ``sys.path``. Calls and replies travel as length-prefixed pickles
over its stdin and a duplicate of its stdout; the real stdout (file
descriptor 1) is sent to ``/dev/null`` first, so native code printing on unit
6 can never corrupt the replies nor break a ``--json`` contract on the
parent's stdout. The child's stderr is the parent's.
"""

from __future__ import annotations

import importlib
import os
import pickle
import select
import struct
import subprocess
import sys
import threading
import time
import traceback
from typing import Any, Callable

__all__ = [
    "PersistentWorker",
    "WorkerCrashed",
    "WorkerFailure",
    "WorkerTaskError",
    "WorkerTimeout",
    "function_path",
]


class WorkerFailure(RuntimeError):
    """A call to a worker did not produce a result (base class)."""


class WorkerTimeout(WorkerFailure):
    """The worker did not answer within the call's timeout; it was killed."""


class WorkerCrashed(WorkerFailure):
    """The worker process died during the call."""


class WorkerTaskError(WorkerFailure):
    """The called function raised an exception that could not be sent back as itself."""


def function_path(func: Callable | str) -> str:
    """Return the ``module:qualname`` path by which a worker imports ``func``.

    Parameters
    ----------
    func : callable or str
        A module-level function, or an already formed ``"module:name"`` path.

    Returns
    -------
    str
        The import path.
    """
    if isinstance(func, str):
        if ":" not in func:
            raise ValueError(f"function path {func!r} must look like 'package.module:function'")
        return func
    module = getattr(func, "__module__", None)
    name = getattr(func, "__qualname__", None)
    if not module or not name or "<" in name or module == "__main__":
        raise ValueError(
            f"{func!r} cannot be called in a worker: pass a module-level function of an "
            "importable module (not a lambda, closure or a function of __main__)"
        )
    return f"{module}:{name}"


def _resolve(path: str) -> Callable:
    module, _, name = path.partition(":")
    obj: Any = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


_HEADER = struct.Struct("<Q")


def _write_msg(fh, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(_HEADER.pack(len(data)))
    fh.write(data)
    fh.flush()


def _read_exact(fh, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = fh.read(n - len(buf))
        if not chunk:
            raise EOFError("worker pipe closed")
        buf += chunk
    return bytes(buf)


def _read_msg(fh) -> Any:
    (n,) = _HEADER.unpack(_read_exact(fh, _HEADER.size))
    return pickle.loads(_read_exact(fh, n))


def serve(quiet: bool = True) -> None:  # pragma: no cover - runs in the child
    """Child side: serve calls read from stdin, answer on the original stdout.

    Standard output (file descriptor 1) is moved out of the way first, so
    nothing the called code prints can corrupt the replies.
    """
    out = os.fdopen(os.dup(1), "wb")
    if quiet:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    else:
        os.dup2(2, 1)
    inp = sys.stdin.buffer
    cache: dict[str, Callable] = {}
    while True:
        try:
            msg = _read_msg(inp)
        except (EOFError, OSError):
            return
        if msg is None:
            return
        kind = msg[0]
        if kind == "path":
            for entry in reversed(msg[1]):
                if entry not in sys.path:
                    sys.path.insert(0, entry)
            continue
        _, path, args, kwargs = msg
        try:
            func = cache.get(path)
            if func is None:
                func = cache[path] = _resolve(path)
            if kind == "resolve":
                reply = ("ok", None)
            else:
                reply = ("ok", func(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - everything goes back to the parent
            tb = traceback.format_exc()
            try:
                pickle.dumps(exc)
                reply = ("err", exc, tb)
            except Exception:
                reply = ("err", WorkerTaskError(f"{type(exc).__name__}: {exc}"), tb)
        try:
            _write_msg(out, reply)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            _write_msg(out, ("err", WorkerTaskError(f"result could not be sent back: {exc}"), ""))


class PersistentWorker:
    """One long-lived child process that runs module-level functions with a timeout.

    Parameters
    ----------
    timeout : float
        Default seconds a call may take before the child is killed.
    start_timeout : float
        Seconds granted to start the child and to import a function's module
        the first time it is called (kept apart from the call's own timeout).
    quiet : bool
        Send the child's stdout (file descriptor 1) to ``/dev/null``.
    name : str
        Label used in error messages.

    Notes
    -----
    Calls are serialised by a lock: one worker runs one call at a time. Use one
    worker per thread or process for parallel work. The child is started on
    the first call and after any timeout or crash. ``close()`` (or the context
    manager) ends it; so does the parent's exit.
    """

    def __init__(
        self, timeout: float = 60.0, start_timeout: float = 30.0, quiet: bool = True,
        name: str = "worker",
    ):
        if not timeout > 0:
            raise ValueError(f"timeout must be > 0, got {timeout}")
        self.timeout = float(timeout)
        self.start_timeout = float(start_timeout)
        self.quiet = bool(quiet)
        self.name = name
        self._proc: subprocess.Popen | None = None
        self._resolved: set[str] = set()
        self._lock = threading.Lock()
        self.n_restarts = 0

    # ------------------------------------------------------------------ process
    @property
    def pid(self) -> int | None:
        """Process id of the live child, or None."""
        return self._proc.pid if self._alive() else None

    def _alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def _start(self) -> None:
        code = f"from daimyo_mdao.workers import serve; serve(quiet={self.quiet!r})"
        # Not an MPI process: under mpirun the child would inherit the launcher's
        # variables, and optvl -> openmdao -> mpi4py would call MPI_Init in it and die.
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(("OMPI_", "PMIX_", "PMI_", "ORTE_", "OPAL_", "HYDRA_"))}
        env["OPENMDAO_USE_MPI"] = "0"
        proc = subprocess.Popen(
            [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=None, close_fds=True, bufsize=0, env=env,
        )
        self._proc = proc
        self._resolved = set()
        _write_msg(proc.stdin, ("path", list(sys.path)))

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - unkillable child
            pass
        for fh in (proc.stdin, proc.stdout):
            try:
                fh.close()
            except OSError:
                pass

    def close(self) -> None:
        """End the child process (politely, then by force)."""
        with self._lock:
            if self._alive():
                try:
                    _write_msg(self._proc.stdin, None)
                    self._proc.wait(2.0)
                except (OSError, subprocess.TimeoutExpired):
                    pass
            self._kill()

    def __enter__(self) -> "PersistentWorker":  # noqa: D105
        return self

    def __exit__(self, *exc) -> None:  # noqa: D105
        self.close()

    def __del__(self):  # noqa: D105  # pragma: no cover - best effort at interpreter exit
        try:
            self._kill()
        except Exception:
            pass

    # --------------------------------------------------------------------- call
    def _read_reply(self, deadline: float, path: str, limit: float) -> Any:
        """Read one length-prefixed reply, watching the deadline and the child."""
        fd = self._proc.stdout.fileno()
        buf = bytearray()
        need = _HEADER.size
        header_done = False
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self._kill()
                self.n_restarts += 1
                raise WorkerTimeout(
                    f"{self.name}: {path} did not answer within {limit:.3g} s; worker killed"
                )
            ready, _, _ = select.select([fd], [], [], min(left, 0.25))
            if not ready:
                if self._proc.poll() is not None:
                    code = self._proc.returncode
                    self._kill()
                    self.n_restarts += 1
                    raise WorkerCrashed(
                        f"{self.name}: worker died during {path} (exit code {code})"
                    )
                continue
            chunk = os.read(fd, need - len(buf))
            if not chunk:
                self._proc.wait(5.0)
                code = self._proc.returncode
                self._kill()
                self.n_restarts += 1
                raise WorkerCrashed(f"{self.name}: worker died during {path} (exit code {code})")
            buf += chunk
            if not header_done and len(buf) >= _HEADER.size:
                (n,) = _HEADER.unpack(bytes(buf[: _HEADER.size]))
                del buf[: _HEADER.size]
                need, header_done = n, True
            if header_done and len(buf) >= need:
                return pickle.loads(bytes(buf[:need]))

    def _send(self, msg) -> None:
        try:
            _write_msg(self._proc.stdin, msg)
        except (OSError, EOFError) as exc:
            self._kill()
            self.n_restarts += 1
            raise WorkerCrashed(f"{self.name}: could not send the call: {exc}") from None

    def call(self, func: Callable | str, *args, timeout: float | None = None, **kwargs) -> Any:
        """Run ``func(*args, **kwargs)`` in the child and return its result.

        Parameters
        ----------
        func : callable or str
            Module-level function (or ``"module:name"``) to run in the child.
        *args, **kwargs
            Picklable arguments.
        timeout : float, optional
            Seconds before the child is killed (default: the worker's).

        Returns
        -------
        object
            The function's return value.

        Raises
        ------
        WorkerTimeout, WorkerCrashed
            The call did not finish; the child was killed and is restarted on
            the next call.
        Exception
            Whatever the function raised, re-raised in the parent.
        """
        path = function_path(func)
        limit = self.timeout if timeout is None else float(timeout)
        with self._lock:
            if not self._alive():
                if self._proc is not None:
                    self._kill()
                    self.n_restarts += 1
                self._start()
            if path not in self._resolved:
                self._send(("resolve", path, (), {}))
                reply = self._read_reply(time.monotonic() + self.start_timeout, path,
                                         self.start_timeout)
                if reply[0] == "ok":
                    self._resolved.add(path)
            if path in self._resolved:
                self._send(("call", path, args, kwargs))
                reply = self._read_reply(time.monotonic() + limit, path, limit)
        if reply[0] == "ok":
            return reply[1]
        _, exc, tb = reply
        if tb and hasattr(exc, "add_note"):
            exc.add_note(f"[raised in {self.name} process]\n{tb}")
        raise exc
