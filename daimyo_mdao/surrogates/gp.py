"""Kriging surrogate of one expensive output, as the Bayesian-optimisation driver uses it.

The model is SMT's ``KRG`` with the Matérn 5/2 correlation (the paper's choice,
Appendix "Gaussian Process Interpolation") and a regressive form: a homoscedastic
nugget ``lambda`` (relative to the process variance, the paper's
``sigma_r^-2 10^lambda``) estimated with the correlation parameters by maximum of the
concentrated likelihood (Eq. MLEr), because the DAIMYO objectives come from Monte
Carlo sampling. In SMT's terms::

    KRG(corr="matern52", poly="constant", eval_noise=True, theta0=..., noise0=...)

SMT 2.15 switches to COBYLA as soon as the noise is estimated (``"TNC not available
yet for noise handling"``) and always adds a random restart to the warm start; measured
on this machine (2 shared cores, so noisy), one fit at 100 points in 6 dimensions
takes 0.25-0.4 s per output, and ``predict_values`` + ``predict_variances`` take
30-80 ms per 1,000 points, which would make one BO iteration on ZDT1 cost several
seconds. This module therefore keeps SMT's model *definition* exactly (the same
standardisation of inputs and outputs, the same product Matérn 5/2 correlation
``prod_k (1 + sqrt5 u_k + 5/3 u_k^2) exp(-sqrt5 u_k)``, ``u_k = theta_k |dx_k|``, the
same generalised-least-squares trend and the same reduced likelihood
``-n log sigma^2 - log |R + lambda I|``) and does two things faster:

* the likelihood is maximised by L-BFGS-B in ``log10`` parameters with its analytic
  gradient (``d l / d p = alpha^T dK alpha / sigma^2 - tr(K^-1 dK)``), warm-started
  from the previous iteration's optimum (plus one fixed restart), with no random
  state at all, so that a fit is a pure function of the data and the warm start;
* prediction is closed-form numpy on the stored Cholesky factor, vectorised over the
  candidate points (no SMT call inside the acquisition loop);
* the correlations, and the likelihood gradient's contraction over all pairs of
  points, run in the compiled loops of :mod:`~daimyo_mdao.surrogates.matern_kernel`
  (bit for bit NumPy's passes, without their ``n x n x d`` arrays); ``kernel="numpy"``
  keeps the passes.

:meth:`KrigingSurrogate.to_smt` builds the equivalent SMT model (``hyper_opt="NoOp"``
with the fitted hyperparameters); the tests check that its likelihood and predictions
agree with this module's to rounding, and that this module's optimum is at least as
likely as SMT's own COBYLA optimum.

Hyperparameters cross iterations in unit-cube coordinates (:class:`GPHyperparameters`,
``theta_unit = theta_smt / X_scale``) because SMT's input scaling (sample mean and
standard deviation) moves as points are added.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import linalg, optimize

from daimyo_mdao.surrogates import matern_kernel

__all__ = ["GPHyperparameters", "KrigingSurrogate", "matern52_correlation"]

_SQRT5 = float(np.sqrt(5.0))
_LN10 = float(np.log(10.0))
#: SMT's jitter when the noise is not estimated (``KrgBased`` option ``nugget``).
SMT_NUGGET = 100.0 * np.finfo(np.double).eps
_CHUNK = 2048
#: smallest squared Cholesky pivot, relative to the largest, accepted as non-singular
_MIN_PIVOT2 = 1e-12


@dataclass(frozen=True)
class GPHyperparameters:
    """Fitted hyperparameters in unit-cube coordinates, used to warm-start a refit.

    Attributes
    ----------
    theta : numpy.ndarray
        Inverse length scales of the product Matérn 5/2 kernel for inputs in the unit
        cube, shape (d,).
    noise : float
        Nugget relative to the process variance (SMT's ``noise``).
    """

    theta: np.ndarray
    noise: float

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-friendly dict that round-trips floats exactly."""
        return {"theta": [float(t) for t in self.theta], "noise": float(self.noise)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "GPHyperparameters":
        """Rebuild from :meth:`to_dict` output."""
        return cls(theta=np.asarray(data["theta"], dtype=float), noise=float(data["noise"]))


def matern52_correlation(theta: np.ndarray, dabs: np.ndarray) -> np.ndarray:
    """Product Matérn 5/2 correlation, as SMT's ``Matern52`` kernel.

    Parameters
    ----------
    theta : numpy.ndarray
        Inverse length scales, shape (d,).
    dabs : numpy.ndarray
        Absolute componentwise differences, shape (..., d).

    Returns
    -------
    numpy.ndarray
        Correlations, shape (...).
    """
    u = dabs * theta
    return np.prod(1.0 + _SQRT5 * u + (5.0 / 3.0) * u * u, axis=-1) * np.exp(
        -_SQRT5 * np.sum(u, axis=-1)
    )


def _cross_correlation(theta: np.ndarray, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Matérn 5/2 correlations between two point sets, (ma, nb), one dimension at a time."""
    poly = np.ones((xa.shape[0], xb.shape[0]))
    total = np.zeros_like(poly)
    for k in range(xa.shape[1]):
        u = np.abs(xa[:, k, None] - xb[None, :, k]) * theta[k]
        poly *= 1.0 + _SQRT5 * u + (5.0 / 3.0) * u * u
        total += u
    return poly * np.exp(-_SQRT5 * total)


def _trend(xn: np.ndarray, poly: str) -> np.ndarray:
    """Regression matrix of SMT's ``constant`` or ``linear`` trend."""
    ones = np.ones((xn.shape[0], 1))
    if poly == "constant":
        return ones
    return np.hstack([ones, xn])


@dataclass
class _Factor:
    """Everything a prediction needs, for fixed hyperparameters (normalised space)."""

    chol: np.ndarray  # lower Cholesky factor of R + (noise + nugget) I
    beta: np.ndarray  # GLS trend coefficients, (p,)
    alpha: np.ndarray  # K^-1 (y - F beta), SMT's gamma, (n,)
    sigma2: float  # process variance of the normalised output
    ft: np.ndarray  # L^-1 F, (n, p)
    g: np.ndarray  # R factor of the QR of ft, (p, p)
    log_likelihood: float  # natural-log version of SMT's reduced likelihood


def _factorize(
    corr: np.ndarray, f: np.ndarray, y: np.ndarray, diag: float
) -> _Factor | None:
    """GLS quantities of SMT's ``LikelihoodEvaluator.evaluate`` (None if not SPD)."""
    n = y.shape[0]
    k = corr.copy()
    k[np.diag_indices(n)] = 1.0 + diag
    try:
        chol = linalg.cholesky(k, lower=True, check_finite=False)
    except (linalg.LinAlgError, ValueError):
        return None
    pivots = np.diag(chol)
    if pivots.min() ** 2 < _MIN_PIVOT2 * pivots.max() ** 2:
        # numerically singular (e.g. the flat limit theta -> 0 with a fixed tiny nugget):
        # the likelihood computed there is rounding noise, so refuse it
        return None
    ft = linalg.solve_triangular(chol, f, lower=True, check_finite=False)
    q, g = linalg.qr(ft, mode="economic", check_finite=False)
    yt = linalg.solve_triangular(chol, y, lower=True, check_finite=False)
    beta = linalg.solve_triangular(g, q.T @ yt, check_finite=False)
    rho = yt - ft @ beta
    sigma2 = max(float(rho @ rho) / n, 1e-300)
    logdet = 2.0 * float(np.sum(np.log(np.diag(chol))))
    alpha = linalg.solve_triangular(chol.T, rho, lower=False, check_finite=False)
    return _Factor(chol, beta, alpha, sigma2, ft, g, -n * np.log(sigma2) - logdet)


class KrigingSurrogate:
    """Ordinary (or universal) kriging with a Matérn 5/2 kernel and an ML nugget.

    Follows the scikit-learn convention: ``__init__`` stores the settings, :meth:`fit`
    returns ``self`` and learned state ends in ``_``.

    Parameters
    ----------
    poly : {"constant", "linear"}
        SMT's regression trend (the paper's ``m(x) = beta^T f(x)``).
    noise : "ml" or float
        ``"ml"`` estimates the relative nugget by maximum likelihood (regressive
        kriging, SMT ``eval_noise=True``); a float fixes it (``0.0`` = SMT's
        interpolating kriging with its ``100 eps`` jitter).
    theta_bounds : tuple of float
        Bounds on SMT's (standardised-input) inverse length scales; SMT's default.
    noise_bounds : tuple of float
        Bounds on the estimated relative nugget. The lower bound keeps the
        correlation matrix well conditioned late in a run, when points cluster.
    maxiter : int
        L-BFGS-B iteration limit per start.
    kernel : {"auto", "numpy"}
        How the correlations and the likelihood gradient's contraction are computed:
        the compiled loops of :mod:`~daimyo_mdao.surrogates.matern_kernel` where Numba
        is installed (``"auto"``; no ``n x n x d`` arrays, the same numbers bit for
        bit), or NumPy's passes, their reference.
    """

    def __init__(
        self,
        poly: Literal["constant", "linear"] = "constant",
        noise: Literal["ml"] | float = "ml",
        theta_bounds: tuple[float, float] = (1e-6, 20.0),
        noise_bounds: tuple[float, float] = (1e-10, 1.0),
        maxiter: int = 100,
        kernel: Literal["auto", "numpy"] = "auto",
    ) -> None:
        if poly not in ("constant", "linear"):
            raise ValueError(f"poly must be 'constant' or 'linear', not {poly!r}")
        if noise != "ml" and not (isinstance(noise, (int, float)) and noise >= 0.0):
            raise ValueError(f"noise must be 'ml' or a non-negative float, not {noise!r}")
        self.poly = poly
        self.noise = noise
        self.theta_bounds = theta_bounds
        self.noise_bounds = noise_bounds
        self.maxiter = maxiter
        if kernel not in ("auto", "numpy"):
            raise ValueError(f"kernel must be 'auto' or 'numpy', not {kernel!r}")
        self.kernel = kernel

    def _compiled(self, d: int) -> bool:
        """Whether the compiled Matérn loops serve inputs of ``d`` dimensions."""
        return getattr(self, "kernel", "auto") != "numpy" and matern_kernel.supports(d)

    def _correlations(self, xn: np.ndarray) -> np.ndarray:
        """Correlation matrix of the normalised training points at ``theta_``."""
        if self._compiled(xn.shape[1]):
            return matern_kernel.correlation_matrix(self.theta_, xn)
        return matern52_correlation(self.theta_, np.abs(xn[:, None, :] - xn[None, :, :]))

    # ------------------------------------------------------------------ fitting
    def fit(
        self, x: np.ndarray, y: np.ndarray, warm_start: GPHyperparameters | None = None
    ) -> "KrigingSurrogate":
        """Fit the hyperparameters by maximum likelihood.

        Parameters
        ----------
        x : numpy.ndarray
            Training inputs, shape (n, d) (the driver passes unit-cube coordinates).
        y : numpy.ndarray
            Training outputs, shape (n,).
        warm_start : GPHyperparameters, optional
            Previous optimum; the fit starts there and from one fixed start, and keeps
            the more likely. Without it, three fixed starts are used.

        Returns
        -------
        KrigingSurrogate
            ``self``.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        y = np.asarray(y, dtype=float).ravel()
        n, d = x.shape
        if n < 2 or y.shape[0] != n:
            raise ValueError(f"need at least 2 training points with matching x and y, got {n}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("training data must be finite")
        self._set_data(x, y)
        xn = self.x_norm_
        # the likelihood's pairs: the points for the compiled loops, else their differences
        pairs = xn if self._compiled(d) else np.abs(xn[:, None, :] - xn[None, :, :])
        f = _trend(xn, self.poly)
        if f.shape[1] > n:
            raise ValueError(f"{n} points cannot fit a {self.poly} trend in {d} dimensions")

        estimate = self.noise == "ml"
        lo_t, hi_t = np.log10(self.theta_bounds)
        lo_n, hi_n = np.log10(self.noise_bounds)
        bounds = [(lo_t, hi_t)] * d + ([(lo_n, hi_n)] if estimate else [])
        starts = []
        if warm_start is not None:
            theta0 = np.asarray(warm_start.theta, dtype=float) * self.x_scale_
            p0 = list(np.log10(np.clip(theta0, *self.theta_bounds)))
            if estimate:
                p0.append(np.log10(np.clip(warm_start.noise, *self.noise_bounds)))
            starts.append(np.array(p0))
            defaults = [(0.5, 1e-6)]
        else:
            defaults = [(0.5, 1e-6), (3.0, 1e-6), (0.5, 1e-2)] if estimate else [(0.5, 0), (3.0, 0)]
        for theta_iso, lam in defaults:
            p0 = [np.log10(theta_iso)] * d + ([np.log10(lam)] if estimate else [])
            starts.append(np.array(p0))

        fixed = 0.0 if estimate else float(self.noise) + SMT_NUGGET

        def objective(p: np.ndarray) -> tuple[float, np.ndarray]:
            return self._neg_log_likelihood(p, pairs, f, estimate, fixed)

        best_p, best_val = None, np.inf
        if np.ptp(self.y_norm_) == 0.0:
            # constant data: nothing to learn, keep the first start
            best_p = starts[0]
        else:
            for p0 in starts:
                p0 = np.clip(p0, [b[0] for b in bounds], [b[1] for b in bounds])
                res = optimize.minimize(
                    objective, p0, jac=True, method="L-BFGS-B", bounds=bounds,
                    options={"maxiter": self.maxiter},
                )
                val = float(res.fun)
                if np.isfinite(val) and val < best_val:
                    best_val, best_p = val, np.asarray(res.x, dtype=float)
            if best_p is None:
                raise np.linalg.LinAlgError("kriging fit failed: correlation matrix not SPD")
        self.theta_ = 10.0 ** best_p[:d]
        self.noise_ = float(10.0 ** best_p[d]) if estimate else float(self.noise)
        self._diag = self.noise_ if estimate else fixed
        self._corr_train = self._correlations(xn)
        fac = self._factorize_robust(f)
        self._fac = fac
        self.log_likelihood_ = fac.log_likelihood
        return self

    def _set_data(self, x: np.ndarray, y: np.ndarray) -> None:
        """Store data and SMT's standardisation (mean, ``ddof=1`` std)."""
        self.x_train_ = x.copy()
        self.y_train_ = y.copy()
        self.x_offset_ = x.mean(axis=0)
        scale = x.std(axis=0, ddof=1) if x.shape[0] > 1 else np.ones(x.shape[1])
        scale[np.abs(scale) < 100.0 * np.finfo(float).eps] = 1.0
        self.x_scale_ = scale
        self.y_mean_ = float(y.mean())
        ystd = float(y.std(ddof=1)) if y.shape[0] > 1 else 1.0
        self.y_std_ = ystd if ystd > 0.0 else 1.0
        self.x_norm_ = (x - self.x_offset_) / self.x_scale_
        self.y_norm_ = (y - self.y_mean_) / self.y_std_

    def _factorize_robust(self, f: np.ndarray) -> _Factor:
        """Factorise at the fitted hyperparameters, adding jitter if needed."""
        diag = self._diag
        for _ in range(8):
            fac = _factorize(self._corr_train, f, self.y_norm_, diag)
            if fac is not None:
                self._diag = diag
                return fac
            diag = max(10.0 * diag, 1e-10)
        raise np.linalg.LinAlgError("kriging correlation matrix is not positive definite")

    def _neg_log_likelihood(
        self, p: np.ndarray, pairs: np.ndarray, f: np.ndarray, estimate: bool, fixed: float
    ) -> tuple[float, np.ndarray]:
        """Minus the reduced log-likelihood and its gradient in log10 parameters.

        ``pairs`` is either the absolute differences of all pairs of normalised points,
        ``(n, n, d)`` (NumPy's passes), or the points themselves, ``(n, d)`` (the
        compiled loops of :mod:`~daimyo_mdao.surrogates.matern_kernel`, bit for bit the
        same).
        """
        compiled = pairs.ndim == 2
        d = pairs.shape[-1]
        theta = 10.0 ** p[:d]
        lam = 10.0 ** p[d] if estimate else fixed
        if compiled:
            corr = matern_kernel.correlation_matrix(theta, pairs)
        else:
            u = pairs * theta
            poly = 1.0 + _SQRT5 * u + (5.0 / 3.0) * u * u
            corr = np.prod(poly, axis=-1) * np.exp(-_SQRT5 * np.sum(u, axis=-1))
        fac = _factorize(corr, f, self.y_norm_, lam)
        if fac is None:
            return 1e10, np.zeros_like(p)
        n = corr.shape[0]
        kinv = linalg.cho_solve((fac.chol, True), np.eye(n), check_finite=False)
        w = np.outer(fac.alpha, fac.alpha) / fac.sigma2 - kinv
        # d corr / d ln theta_k = corr * (-(5/3) u^2 (1 + sqrt5 u) / poly)
        if compiled:
            grad = matern_kernel.log_correlation_gradient(theta, pairs, w * corr)
        else:
            dlog = -(5.0 / 3.0) * u * u * (1.0 + _SQRT5 * u) / poly
            grad = np.einsum("ij,ijk->k", w * corr, dlog)
        if estimate:
            grad = np.append(grad, lam * np.trace(w))
        return -fac.log_likelihood, -_LN10 * grad

    # -------------------------------------------------------------- prediction
    @property
    def hyperparameters_(self) -> GPHyperparameters:
        """Fitted hyperparameters in unit-cube coordinates (for warm starts)."""
        return GPHyperparameters(theta=self.theta_ / self.x_scale_, noise=self.noise_)

    def predict(self, x: np.ndarray, return_variance: bool = True):
        """Posterior mean and variance of the latent function.

        Parameters
        ----------
        x : numpy.ndarray
            Points, shape (m, d).
        return_variance : bool
            Also return the variance (SMT's ``predict_variances``: the latent
            function's, without the nugget).

        Returns
        -------
        mean : numpy.ndarray
            Shape (m,).
        variance : numpy.ndarray
            Shape (m,), only if ``return_variance``.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        m = x.shape[0]
        mean = np.empty(m)
        var = np.empty(m) if return_variance else None
        fac = self._fac
        for start in range(0, m, _CHUNK):
            xs = (x[start:start + _CHUNK] - self.x_offset_) / self.x_scale_
            if self._compiled(xs.shape[1]):
                r = matern_kernel.cross_correlation(self.theta_, xs, self.x_norm_)
            else:
                r = _cross_correlation(self.theta_, xs, self.x_norm_)
            ftr = _trend(xs, self.poly)
            mean[start:start + _CHUNK] = self.y_mean_ + self.y_std_ * (
                ftr @ fac.beta + r @ fac.alpha
            )
            if return_variance:
                rt = linalg.solve_triangular(fac.chol, r.T, lower=True, check_finite=False)
                u = linalg.solve_triangular(
                    fac.g.T, fac.ft.T @ rt - ftr.T, lower=True, check_finite=False
                )
                b = 1.0 - np.sum(rt * rt, axis=0) + np.sum(u * u, axis=0)
                var[start:start + _CHUNK] = np.maximum(fac.sigma2 * self.y_std_**2 * b, 0.0)
        if return_variance:
            return mean, var
        return mean

    def condition(self, x_new: np.ndarray, y_new: np.ndarray) -> "KrigingSurrogate":
        """Return a copy conditioned on extra points with the same hyperparameters.

        The standardisation and the correlation parameters are kept; the GLS trend,
        process variance and weights are recomputed. Used by the kriging-believer and
        constant-liar batch strategies.

        Parameters
        ----------
        x_new : numpy.ndarray
            Extra inputs, shape (k, d).
        y_new : numpy.ndarray
            Extra outputs, shape (k,).

        Returns
        -------
        KrigingSurrogate
            A new fitted model.
        """
        new = KrigingSurrogate(self.poly, self.noise, self.theta_bounds, self.noise_bounds,
                               self.maxiter, getattr(self, "kernel", "auto"))
        x_new = np.atleast_2d(np.asarray(x_new, dtype=float))
        y_new = np.asarray(y_new, dtype=float).ravel()
        for name in ("x_offset_", "x_scale_", "y_mean_", "y_std_", "theta_", "noise_", "_diag"):
            setattr(new, name, getattr(self, name))
        new.x_train_ = np.vstack([self.x_train_, x_new])
        new.y_train_ = np.concatenate([self.y_train_, y_new])
        new.x_norm_ = (new.x_train_ - new.x_offset_) / new.x_scale_
        new.y_norm_ = (new.y_train_ - new.y_mean_) / new.y_std_
        xn = new.x_norm_
        new._corr_train = new._correlations(xn)
        new._fac = new._factorize_robust(_trend(xn, new.poly))
        new.log_likelihood_ = new._fac.log_likelihood
        return new

    # --------------------------------------------------------------------- SMT
    def smt_options(self) -> dict[str, Any]:
        """Options of the SMT ``KRG`` that reproduces this fitted model."""
        estimate = self.noise == "ml"
        opts: dict[str, Any] = {
            "corr": "matern52",
            "poly": self.poly,
            "theta0": [float(t) for t in self.theta_],
            "theta_bounds": [min(self.theta_bounds[0], float(self.theta_.min())),
                             max(self.theta_bounds[1], float(self.theta_.max()))],
            "hyper_opt": "NoOp",
            "print_global": False,
        }
        if estimate:
            opts.update(eval_noise=True, noise0=[self._diag],
                        noise_bounds=[min(self.noise_bounds[0], self._diag),
                                      max(self.noise_bounds[1], self._diag)])
        else:
            opts.update(noise0=[float(self.noise)])
        return opts

    def to_smt(self):
        """Build and train the equivalent SMT ``KRG`` (no hyperparameter search).

        Returns
        -------
        smt.surrogate_models.KRG
            The trained SMT model, on this model's training data.
        """
        from smt.surrogate_models import KRG

        sm = KRG(**self.smt_options())
        sm.set_training_values(self.x_train_, self.y_train_)
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            sm.train()
        return sm
