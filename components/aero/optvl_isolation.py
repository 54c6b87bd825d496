"""OptVL solvers that load this environment's AVL library, isolated from the machine.

The problem
-----------
OptVL's ``OVLSolver`` loads a private copy of its Fortran extension
``libavl*.so`` per solver (own Fortran common blocks: independent solvers in one
process) through ``optvl.MExt.MExt``, which copies it into a fresh folder of the
temp directory and, on Linux, relies on ONE machine-wide symlink at the
hard-coded path ``/tmp/optvl.libs``, made once to the *first* environment's
``site-packages/optvl.libs`` and never updated (the copy finds its gfortran
libraries through ``RPATH $ORIGIN/../optvl.libs``). Every other environment
silently loads the first one's libraries, and all fail (``FileExistsError``)
once it is deleted and the link dangles; failed loads leave their copy behind.

What this module does
---------------------
:func:`isolated_solver` builds an ``OVLSolver`` with ``optvl.optvl_class``'s
``MExt`` replaced, for that construction only (under a lock, restored in a
``finally``), by :class:`PrivateLibrary`, which

1. finds this interpreter's ``optvl`` package folder and its sibling
   ``optvl.libs`` (:func:`optvl_paths`; an error if either is missing);
2. makes a private folder ``daimyo-optvl-<pid>-<n>-XXXX`` in the temp
   directory holding a symlink ``optvl.libs`` to this environment's real
   folder and a package folder with a copy of the library, so that the copy's
   ``$ORIGIN/../optvl.libs`` is that symlink and nothing else;
3. imports the copy with the extension-module loader under a unique module
   name (no ``sys.path`` or ``sys.modules`` entry);
4. removes the private folder at once: the loaded library stays mapped, so no
   copy is left behind, even when the worker is killed with SIGKILL;
5. checks in ``/proc/self/maps`` that the gfortran library really mapped is
   this environment's (:func:`check_loaded_libraries`).

``/tmp/optvl.libs`` is never created, read nor followed. Every failure of this
environment (OptVL missing, ``optvl.libs`` missing, copy or import failure,
OptVL internals that no longer fit) raises one
:class:`~daimyo_mdao.components.aero.errors.AVLEnvironmentError` naming the
cause. Other platforms keep OptVL's own loader (it uses no machine-wide path
on macOS or Windows).
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import importlib.util
import itertools
import os
import shutil
import sys
import tempfile
import threading
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from daimyo_mdao.components.aero.errors import AVLEnvironmentError

#: Name of the folder of OptVL's bundled shared libraries, next to the package.
LIBS_DIR_NAME = "optvl.libs"

_LOCK = threading.Lock()
_COUNTER = itertools.count()
_REINSTALL = "reinstall it: pip install --force-reinstall optvl"


@dataclass(frozen=True)
class OptVLPaths:
    """Where this interpreter's OptVL lives.

    Attributes
    ----------
    package_dir : Path
        The ``optvl`` package folder (symlinks resolved).
    libs_dir : Path
        Its sibling :data:`LIBS_DIR_NAME` (symlinks resolved).
    """

    package_dir: Path
    libs_dir: Path


def optvl_paths(package_dir: str | Path | None = None) -> OptVLPaths:
    """Locate this interpreter's ``optvl`` package and its ``optvl.libs`` folder.

    Parameters
    ----------
    package_dir : str or Path, optional
        The package folder (default: found with ``importlib``, without
        importing OptVL).

    Returns
    -------
    OptVLPaths
        Both folders, symlinks resolved.

    Raises
    ------
    AVLEnvironmentError
        OptVL is not installed, or its library folder is missing.
    """
    if package_dir is None:
        spec = importlib.util.find_spec("optvl")
        if spec is None or not spec.submodule_search_locations:
            raise AVLEnvironmentError(
                f"OptVL (AVL) is not installed for {sys.executable}: pip install optvl"
            )
        package_dir = list(spec.submodule_search_locations)[0]
    pkg = Path(package_dir).resolve()
    libs = pkg.parent / LIBS_DIR_NAME
    if not libs.is_dir():
        raise AVLEnvironmentError(
            f"OptVL's library folder {libs} is missing (OptVL installed at {pkg}); {_REINSTALL}"
        )
    return OptVLPaths(pkg, libs.resolve())


def mapped_paths() -> list[str]:
    """Return the files mapped into this process (``/proc/self/maps``), once each.

    Returns
    -------
    list of str
        Paths as the kernel shows them (symlinks resolved), without the
        ``" (deleted)"`` mark of unlinked files.

    Raises
    ------
    AVLEnvironmentError
        The map cannot be read.
    """
    seen: dict[str, None] = {}
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="surrogateescape") as fh:
            lines = fh.readlines()
    except OSError as exc:
        raise AVLEnvironmentError(
            f"cannot read /proc/self/maps to check which libraries AVL loaded: "
            f"{exc.strerror or exc}"
        ) from None
    for line in lines:
        fields = line.rstrip("\n").split(maxsplit=5)
        if len(fields) == 6 and fields[5].startswith("/"):
            seen[fields[5].removesuffix(" (deleted)")] = None
    return list(seen)


def check_loaded_libraries(libs_dir: str | Path) -> list[str]:
    """Check that the gfortran library mapped into this process is the one of ``libs_dir``.

    Parameters
    ----------
    libs_dir : str or Path
        This environment's ``optvl.libs``.

    Returns
    -------
    list of str
        The mapped files of ``libs_dir`` (real paths).

    Raises
    ------
    AVLEnvironmentError
        No libgfortran of ``libs_dir`` is mapped, or a library named like one
        of ``libs_dir`` is mapped from another folder.
    """
    libs = Path(libs_dir).resolve()
    names = set(os.listdir(libs))
    ours, foreign = [], []
    for path in mapped_paths():
        name = os.path.basename(path)
        if name in names:
            (ours if Path(os.path.realpath(path)).parent == libs else foreign).append(path)
    if foreign:
        raise AVLEnvironmentError(
            f"AVL loaded {', '.join(foreign)} instead of the libraries of this "
            f"environment's {libs}"
        )
    if not any(os.path.basename(p).startswith("libgfortran") for p in ours):
        raise AVLEnvironmentError(
            f"AVL did not load the gfortran library of this environment's {libs}; {_REINSTALL}"
        )
    return ours


class PrivateLibrary:
    """A private copy of OptVL's extension, loaded as ``optvl.MExt.MExt`` would (Linux).

    Parameters
    ----------
    paths : OptVLPaths
        This environment's OptVL.
    lib_name : str
        Extension module name (``"libavl"``).
    lib_so_file : str, optional
        File name of the extension in the package folder.

    Attributes
    ----------
    _module : module
        The loaded copy (the attribute ``OVLSolver`` reads from ``MExt``).

    Raises
    ------
    AVLEnvironmentError
        The library is missing, or could not be copied, loaded or checked.
    """

    def __init__(self, paths: OptVLPaths, lib_name: str, lib_so_file: str | None = None):
        so_name = lib_so_file or f"{lib_name}.so"
        src = paths.package_dir / so_name
        if not src.is_file():
            raise AVLEnvironmentError(f"OptVL's AVL library {src} is missing; {_REINSTALL}")
        tag = f"daimyo_optvl_{os.getpid()}_{next(_COUNTER)}"
        try:
            private = Path(tempfile.mkdtemp(prefix=tag.replace("_", "-") + "-"))
        except OSError as exc:
            raise AVLEnvironmentError(
                f"cannot create a private folder for AVL's library in {tempfile.gettempdir()}: "
                f"{exc.strerror or exc}"
            ) from None
        step = "copy"
        try:
            os.symlink(paths.libs_dir, private / LIBS_DIR_NAME, target_is_directory=True)
            (private / tag).mkdir()
            copy = private / tag / so_name
            shutil.copyfile(src, copy)
            step = "load"
            name = f"{tag}.{lib_name}"
            loader = importlib.machinery.ExtensionFileLoader(name, str(copy))
            spec = importlib.util.spec_from_file_location(name, str(copy), loader=loader)
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
        except (OSError, ImportError) as exc:
            hint = ""
            if "map segment" in str(exc):
                hint = f" (is {tempfile.gettempdir()} mounted noexec? set TMPDIR to another folder)"
            detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise AVLEnvironmentError(
                f"cannot {step} OptVL's AVL library {src} in {private}: {detail}{hint}"
            ) from None
        finally:
            shutil.rmtree(private, ignore_errors=True)
        check_loaded_libraries(paths.libs_dir)
        self._module = module


@contextlib.contextmanager
def _private_mext(optvl_class: types.ModuleType) -> Iterator[list[PrivateLibrary]]:
    """Replace ``optvl_class.MExt`` by :class:`PrivateLibrary` for the ``with`` block."""
    original = getattr(optvl_class, "MExt", None)
    if not callable(getattr(original, "MExt", None)):
        raise AVLEnvironmentError(
            "OptVL's internals changed (no optvl.optvl_class.MExt.MExt): daimyo cannot load "
            "AVL isolated from /tmp/optvl.libs; install an OptVL version this project supports"
        )
    paths = optvl_paths(Path(optvl_class.__file__).resolve().parent)
    loaded: list[PrivateLibrary] = []

    def mext(lib_name: str, package_name: str | None = None, pip_name: str | None = None,
             lib_so_file: str | None = None, debug: bool = False) -> PrivateLibrary:
        lib = PrivateLibrary(paths, lib_name, lib_so_file)
        loaded.append(lib)
        return lib

    optvl_class.MExt = types.SimpleNamespace(MExt=mext)
    try:
        yield loaded
    finally:
        optvl_class.MExt = original


def isolated_solver(**kwargs: Any) -> Any:
    """Construct an ``optvl.OVLSolver`` with its own private copy of this environment's AVL.

    Parameters
    ----------
    **kwargs
        ``OVLSolver`` arguments (e.g. ``input_dict``).

    Returns
    -------
    optvl.OVLSolver
        The solver; its Fortran state is independent of every other solver's.

    Raises
    ------
    AVLEnvironmentError
        OptVL cannot run in this environment (see the module notes).
    """
    try:
        from optvl import OVLSolver, optvl_class
    except ImportError as exc:
        raise AVLEnvironmentError(
            f"OptVL (AVL) cannot be imported for {sys.executable}: {exc}"
        ) from None
    if sys.platform != "linux":
        return OVLSolver(**kwargs)
    with _LOCK, _private_mext(optvl_class) as loaded:
        solver = OVLSolver(**kwargs)
    if not loaded:
        raise AVLEnvironmentError(
            "OptVL's internals changed (OVLSolver no longer loads AVL through MExt): "
            "install an OptVL version this project supports"
        )
    return solver
