"""Errors of the AVL model: a design AVL cannot analyse, or an environment where AVL cannot run."""

from __future__ import annotations


class AVLError(RuntimeError):
    """AVL did not give a usable answer for this design (non-finite, no trim convergence)."""


class AVLEnvironmentError(AVLError):
    """AVL cannot run in this environment at all, whatever the design.

    OptVL missing, its ``optvl.libs`` missing, its library not copied, loaded
    or checked (see :mod:`~daimyo_mdao.components.aero.optvl_isolation`). A subclass
    of :class:`AVLError`, so every handler of AVL failures (an OpenMDAO model
    records a failed design) handles it; the command line tells it apart
    (``error:`` and exit 2).
    """
