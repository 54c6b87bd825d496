"""Exception types shared by the framework, the components and the command line."""

from __future__ import annotations


class BadInputError(ValueError):
    """A user-supplied value breaks a documented rule.

    The command line turns it into one line ``error: ...`` on stderr and exit
    status 2; inside an OpenMDAO model the components raise
    :class:`openmdao.api.AnalysisError` with the same message instead, so that
    a driver records a failed point.
    """
