r"""Trained kriging models as plain arrays, with vectorised numpy and CasADi predictors.

A kriging (Gaussian-process) interpolator with a polynomial trend predicts

.. math::

    \hat y(x) = y_0 + y_s \left( f(\tilde x)^T \beta + r(\tilde x)^T \gamma \right),
    \qquad \tilde x = (x - x_0) / x_s,
    \qquad r_i(\tilde x) = \exp\Big(-\sum_j \theta_j (\tilde x_j - \tilde x_{i,j})^2\Big)

with ``f`` the trend basis (``constant``: ``[1]``; ``linear``: ``[1, x~]``),
``x~_i`` the normalised training inputs and ``gamma = R^-1 (y~ - F beta)``.
Everything the prediction needs is therefore a handful of arrays
(:class:`KrigingArrays`), which can cross OpenMDAO, recorder and MPI
boundaries, and be evaluated in closed form for many points at once
(:func:`predict`), for several models sharing training inputs
(:func:`predict_many`), or symbolically (:func:`casadi_expression`).

:func:`export_smt` extracts the arrays from a trained SMT ``KRG`` (``smt``'s
own kriging) or ``GPX`` (the egobox-backed one, much faster to train), with
the squared-exponential kernel and a constant or linear trend; the tests
check agreement with SMT's ``predict_values`` to 1e-8 relative.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "KrigingArrays",
    "casadi_expression",
    "casadi_function",
    "export_smt",
    "predict",
    "predict_many",
    "stack",
    "symmetrized",
    "unstack",
]

TRENDS = ("constant", "linear")


@dataclass(frozen=True)
class KrigingArrays:
    """One trained kriging model as plain arrays (squared-exponential kernel).

    Attributes
    ----------
    x_train : ndarray, shape (n, d)
        Normalised training inputs ``(x - x_offset) / x_scale``.
    x_offset, x_scale : ndarray, shape (d,)
        Input normalisation.
    theta : ndarray, shape (d,)
        Kernel weights in ``exp(-sum theta_j dx_j^2)`` of normalised inputs.
    beta : ndarray, shape (p,)
        Trend coefficients (``p = 1`` constant, ``d + 1`` linear).
    gamma : ndarray, shape (n,)
        Kriging weights.
    y_offset, y_scale : float
        Output normalisation.
    trend : str
        ``"constant"`` or ``"linear"``.
    """

    x_train: np.ndarray
    x_offset: np.ndarray
    x_scale: np.ndarray
    theta: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    y_offset: float
    y_scale: float
    trend: str = "constant"

    def __post_init__(self):  # noqa: D105
        if self.trend not in TRENDS:
            raise ValueError(f"unknown trend {self.trend!r}; choose one of {TRENDS}")
        n, d = np.shape(self.x_train)
        p = 1 if self.trend == "constant" else d + 1
        shapes = {"x_offset": (d,), "x_scale": (d,), "theta": (d,), "beta": (p,),
                  "gamma": (n,)}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(
                    f"kriging array {name} has shape {np.shape(getattr(self, name))}, "
                    f"expected {shape}"
                )

    @property
    def n_train(self) -> int:
        """Number of training points."""
        return int(np.shape(self.x_train)[0])

    @property
    def dim(self) -> int:
        """Input dimension."""
        return int(np.shape(self.x_train)[1])

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the model as a dict of float arrays (``trend`` as ``is_linear``)."""
        return {
            "x_train": np.asarray(self.x_train, float), "x_offset": np.asarray(self.x_offset),
            "x_scale": np.asarray(self.x_scale), "theta": np.asarray(self.theta),
            "beta": np.asarray(self.beta), "gamma": np.asarray(self.gamma),
            "y_offset": np.array(float(self.y_offset)), "y_scale": np.array(float(self.y_scale)),
            "is_linear": np.array(1.0 if self.trend == "linear" else 0.0),
        }

    @classmethod
    def from_arrays(cls, d: Mapping[str, Any]) -> "KrigingArrays":
        """Inverse of :meth:`to_arrays`."""
        return cls(
            x_train=np.asarray(d["x_train"], float), x_offset=np.asarray(d["x_offset"], float),
            x_scale=np.asarray(d["x_scale"], float), theta=np.asarray(d["theta"], float),
            beta=np.asarray(d["beta"], float).ravel(), gamma=np.asarray(d["gamma"], float).ravel(),
            y_offset=float(np.ravel(d["y_offset"])[0]), y_scale=float(np.ravel(d["y_scale"])[0]),
            trend="linear" if float(np.ravel(d["is_linear"])[0]) > 0.5 else "constant",
        )


def _basis(xn: np.ndarray, trend: str) -> np.ndarray:
    ones = np.ones(xn.shape[:-1] + (1,))
    return ones if trend == "constant" else np.concatenate([ones, xn], axis=-1)


def predict(model: KrigingArrays, x: np.ndarray) -> np.ndarray:
    """Predict at many points in closed form.

    Parameters
    ----------
    model : KrigingArrays
        The model.
    x : ndarray, shape (m, d) or (d,)
        Points (original units).

    Returns
    -------
    ndarray, shape (m,)
        Predictions (one value for a single point given as shape (d,)).
    """
    x = np.asarray(x, float)
    single = x.ndim == 1
    xn = (np.atleast_2d(x) - model.x_offset) / model.x_scale
    diff = xn[:, None, :] - model.x_train[None, :, :]
    r = np.exp(-np.einsum("mnd,d->mn", diff * diff, model.theta))
    y = _basis(xn, model.trend) @ model.beta + r @ model.gamma
    out = model.y_offset + model.y_scale * y
    return out[0] if single else out


def symmetrized(model: KrigingArrays, signs: np.ndarray, parity: int) -> KrigingArrays:
    r"""Return the exactly even or odd part of a model under a reflection of its inputs.

    With the reflection ``M x = signs * x`` (each input kept or negated), the result
    predicts

    .. math:: \hat y_s(x) = \tfrac12 \left( \hat y(x) + p\, \hat y(M x) \right),
              \qquad p = \pm 1,

    which is even (``p = 1``) or odd (``p = -1``) under ``M`` to round-off, and equals
    the model wherever the model already has that symmetry. It is again a kriging
    predictor of the same kernel and trend, on the training points and their mirror
    images (twice as many) with halved weights, so every predictor of this module
    evaluates it. Used for quantities that a symmetric system makes exactly even or
    odd (an airframe's side force, roll and yaw moment under the mirror image).

    Parameters
    ----------
    model : KrigingArrays
        The model fitted on the original data.
    signs : ndarray, shape (d,)
        ``+1`` for inputs kept, ``-1`` for inputs negated by the reflection.
    parity : {1, -1}
        Even or odd part.

    Returns
    -------
    KrigingArrays
        The symmetric model (``2 n`` training points).
    """
    m = np.asarray(signs, float).ravel()
    if m.shape != (model.dim,) or not np.all(np.abs(m) == 1.0):
        raise ValueError(f"signs must hold {model.dim} entries of +1 or -1")
    if parity not in (1, -1):
        raise ValueError("parity must be 1 (even part) or -1 (odd part)")
    o, sc = np.asarray(model.x_offset, float), np.asarray(model.x_scale, float)
    # normalised image of M x: m x~ + (m - 1) o / sc; the kernel of M x against t_i is the
    # kernel of x against t'_i = m (t_i - (m - 1) o / sc)
    shift = (m - 1.0) * o / sc
    mirrored = m * (np.asarray(model.x_train, float) - shift)
    beta = np.asarray(model.beta, float)
    if model.trend == "linear":
        b0 = 0.5 * (beta[0] + parity * (beta[0] + float(beta[1:] @ shift)))
        beta = np.concatenate([[b0], 0.5 * beta[1:] * (1.0 + parity * m)])
    else:
        beta = 0.5 * (1.0 + parity) * beta
    gamma = 0.5 * np.asarray(model.gamma, float)
    return KrigingArrays(
        x_train=np.concatenate([model.x_train, mirrored]), x_offset=o.copy(), x_scale=sc.copy(),
        theta=np.asarray(model.theta, float).copy(), beta=beta,
        gamma=np.concatenate([gamma, parity * gamma]),
        y_offset=0.5 * (1.0 + parity) * float(model.y_offset), y_scale=float(model.y_scale),
        trend=model.trend,
    )


@dataclass(frozen=True)
class _Stack:
    x_train: np.ndarray   # (k, n, d)
    x_offset: np.ndarray  # (k, d)
    x_scale: np.ndarray   # (k, d)
    theta: np.ndarray     # (k, d)
    beta: np.ndarray      # (k, p)
    gamma: np.ndarray     # (k, n)
    y_offset: np.ndarray  # (k,)
    y_scale: np.ndarray   # (k,)
    trend: str
    shared: bool


def stack(models: Sequence[KrigingArrays]) -> _Stack:
    """Stack models of equal shape for :func:`predict_many` (shared-input fast path detected)."""
    if not models:
        raise ValueError("stack() needs at least one model")
    trend = models[0].trend
    if any(m.trend != trend for m in models):
        raise ValueError("stacked kriging models must share the trend")
    xt = np.stack([m.x_train for m in models])
    xo = np.stack([m.x_offset for m in models])
    xs = np.stack([m.x_scale for m in models])
    shared = bool(
        np.array_equal(xt, np.broadcast_to(xt[0], xt.shape))
        and np.array_equal(xo, np.broadcast_to(xo[0], xo.shape))
        and np.array_equal(xs, np.broadcast_to(xs[0], xs.shape))
    )
    return _Stack(
        x_train=xt, x_offset=xo, x_scale=xs, theta=np.stack([m.theta for m in models]),
        beta=np.stack([m.beta for m in models]), gamma=np.stack([m.gamma for m in models]),
        y_offset=np.array([m.y_offset for m in models]),
        y_scale=np.array([m.y_scale for m in models]), trend=trend, shared=shared,
    )


def unstack(s: _Stack) -> list[KrigingArrays]:
    """Inverse of :func:`stack`."""
    return [
        KrigingArrays(s.x_train[k], s.x_offset[k], s.x_scale[k], s.theta[k], s.beta[k],
                      s.gamma[k], float(s.y_offset[k]), float(s.y_scale[k]), s.trend)
        for k in range(s.theta.shape[0])
    ]


def predict_many(models: Sequence[KrigingArrays] | _Stack, x: np.ndarray) -> np.ndarray:
    """Predict several models at many points, vectorised over both.

    Parameters
    ----------
    models : sequence of KrigingArrays or the result of :func:`stack`
        Models of equal input dimension, training size and trend. Pass a
        pre-stacked set when calling repeatedly (e.g. every time step).
    x : ndarray, shape (m, d)
        Points.

    Returns
    -------
    ndarray, shape (m, k)
        Prediction of model ``k`` at point ``m``.
    """
    s = models if isinstance(models, _Stack) else stack(models)
    x = np.atleast_2d(np.asarray(x, float))
    if s.shared:
        xn = (x - s.x_offset[0]) / s.x_scale[0]                   # (m, d)
        diff = xn[:, None, :] - s.x_train[0][None, :, :]          # (m, n, d)
        m, n, d = diff.shape
        r = np.exp(-((diff * diff).reshape(m * n, d) @ s.theta.T))  # (m n, k)
        f = _basis(xn, s.trend)                                    # (m, p)
        y = f @ s.beta.T + np.einsum("mnk,kn->mk", r.reshape(m, n, -1), s.gamma)
    else:
        xn = (x[None, :, :] - s.x_offset[:, None, :]) / s.x_scale[:, None, :]  # (k, m, d)
        diff = xn[:, :, None, :] - s.x_train[:, None, :, :]                 # (k, m, n, d)
        r = np.exp(-np.einsum("kmnd,kd->kmn", diff * diff, s.theta))
        f = _basis(xn, s.trend)                                              # (k, m, p)
        y = (np.einsum("kmp,kp->mk", f, s.beta) + np.einsum("kmn,kn->mk", r, s.gamma))
    return s.y_offset[None, :] + s.y_scale[None, :] * y


def casadi_expression(model: KrigingArrays, x):
    """Symbolic prediction: a CasADi expression of a (d, 1) symbol or expression ``x``.

    Parameters
    ----------
    model : KrigingArrays
        The model.
    x : casadi.SX or casadi.MX, shape (d, 1)
        Input.

    Returns
    -------
    casadi.SX or casadi.MX
        The scalar prediction.
    """
    import casadi as ca

    n, d = model.x_train.shape
    xn = (x - ca.DM(model.x_offset)) / ca.DM(model.x_scale)           # (d, 1)
    diff = ca.repmat(xn.T, n, 1) - ca.DM(model.x_train)               # (n, d)
    r = ca.exp(-ca.mtimes(diff * diff, ca.DM(model.theta)))           # (n, 1)
    basis = ca.DM.ones(1, 1) if model.trend == "constant" else ca.vertcat(1, xn)
    y = ca.dot(basis, ca.DM(model.beta)) + ca.dot(r, ca.DM(model.gamma))
    return model.y_offset + model.y_scale * y


def casadi_function(models: Sequence[KrigingArrays], name: str = "kriging"):
    """Build a CasADi ``Function`` ``x (d, 1) -> y (k, 1)`` of one or several models."""
    import casadi as ca

    d = models[0].dim
    x = ca.SX.sym("x", d, 1)
    y = ca.vertcat(*[casadi_expression(m, x) for m in models])
    return ca.Function(name, [x], [y], ["x"], ["y"])


# -------------------------------------------------------------------------- export
def _export_krg(model) -> KrigingArrays:
    corr = model.options["corr"]
    if corr != "squar_exp":
        raise ValueError(f"only the squared-exponential kernel is exported, model has {corr!r}")
    poly = model.options["poly"]
    if poly not in TRENDS:
        raise ValueError(f"only constant and linear trends are exported, model has {poly!r}")
    if type(model).__name__ != "KRG":
        raise ValueError(f"SMT model {type(model).__name__} is not exported (use KRG or GPX)")
    par = model.optimal_par
    return KrigingArrays(
        x_train=np.asarray(model.X_norma, float).copy(),
        x_offset=np.asarray(model.X_offset, float).ravel().copy(),
        x_scale=np.asarray(model.X_scale, float).ravel().copy(),
        theta=np.asarray(model.optimal_theta, float).ravel().copy(),
        beta=np.asarray(par["beta"], float).ravel().copy(),
        gamma=np.asarray(par["gamma"], float).ravel().copy(),
        y_offset=float(np.asarray(model.y_mean).ravel()[0]),
        y_scale=float(np.asarray(model.y_std).ravel()[0]),
        trend=poly,
    )


def _arr(node: Mapping[str, Any]) -> np.ndarray:
    return np.asarray(node["data"], float).reshape(node["dim"])


def _export_gpx(model) -> KrigingArrays:
    if model.options["corr"] != "squar_exp":
        raise ValueError("only the squared-exponential kernel is exported")
    if model.options["kpls_dim"]:
        raise ValueError("GPX models with KPLS reduction are not exported")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gpx.json"
        model._gpx.save(str(path))
        data = json.loads(path.read_text())
    experts = data["moe"]["experts"]
    if len(experts) != 1:
        raise ValueError("GPX mixtures of several experts are not exported")
    e = experts[0]
    mean = e["params"]["mean"]
    trend = {"ConstantMean": "constant", "LinearMean": "linear"}.get(mean)
    if trend is None:
        raise ValueError(f"GPX trend {mean!r} is not exported")
    if e["params"]["corr"] != "SquaredExponential":
        raise ValueError(f"GPX kernel {e['params']['corr']!r} is not exported")
    w = _arr(e["w_star"])
    if not np.allclose(w, np.eye(w.shape[0])):
        raise ValueError("GPX models with a projection (w_star != I) are not exported")
    return KrigingArrays(
        x_train=_arr(e["xt_norm"]["data"]),
        x_offset=_arr(e["xt_norm"]["mean"]).ravel(),
        x_scale=_arr(e["xt_norm"]["std"]).ravel(),
        # egobox's squared exponential is exp(-1/2 sum (theta_j dx_j)^2)
        theta=0.5 * _arr(e["theta"]).ravel() ** 2,
        beta=_arr(e["inner_params"]["beta"]).ravel(),
        gamma=_arr(e["inner_params"]["gamma"]).ravel(),
        y_offset=float(_arr(e["yt_norm"]["mean"]).ravel()[0]),
        y_scale=float(_arr(e["yt_norm"]["std"]).ravel()[0]),
        trend=trend,
    )


def export_smt(model) -> KrigingArrays:
    """Export a trained SMT ``KRG`` or ``GPX`` model (one output) to plain arrays.

    Parameters
    ----------
    model : smt.surrogate_models.KRG or smt.surrogate_models.GPX
        Trained, squared-exponential kernel, constant or linear trend, no KPLS.

    Returns
    -------
    KrigingArrays
        Arrays whose :func:`predict` equals ``model.predict_values``.

    Raises
    ------
    ValueError
        For a model or option that the closed form above does not cover.
    """
    name = type(model).__name__
    if name == "GPX":
        return _export_gpx(model)
    if name == "KRG":
        return _export_krg(model)
    raise ValueError(f"cannot export SMT model {name}: use KRG or GPX")
