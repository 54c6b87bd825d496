"""daimyo-mdao: the DAIMYO first-time-right dynamic design architecture on OpenMDAO.

The framework core (this package) is independent of the tail-sitter: the
nesting helper, the Bayesian-optimisation driver, surrogate export, uncertainty
propagation and plotting. The tail-sitter blocks of the paper's XDSM live in
:mod:`daimyo_mdao.components`, the assembled problems in
:mod:`daimyo_mdao.problems`.
"""

__version__ = "0.1.0"

from daimyo_mdao.mpi_runtime import guard_serial_mpi as _guard_serial_mpi

_guard_serial_mpi()
