"""Lognormal fragility curves fitted by maximum likelihood (plain NumPy/SciPy, no Taichi).

A fragility curve is the probability that a run's displacement exceeds a threshold, as a
function of an intensity measure IM (PGA, Arias intensity):

    P(D > d | IM) = Phi( ln(IM / theta) / beta ),

with median theta (the IM at which half the runs exceed d) and dispersion beta. Each run is a
Bernoulli trial (exceeded or not), so the likelihood of the sample is

    L(theta, beta) = prod_i  p_i^y_i (1 - p_i)^(1 - y_i),   p_i = Phi(ln(IM_i / theta) / beta),

maximised over (ln theta, ln beta) (Baker 2015, Earthquake Spectra 31(1), "Efficient analytical
fragility function fitting using dynamic structural analysis", eq. 11, where runs at the same IM
are grouped as binomial counts; the per-run form here is the same likelihood). The standard
errors come from the observed information (the inverse Hessian of -ln L, by central differences
in (ln theta, beta)).

The maximum likelihood estimate does not exist when no run exceeds, when every run does, or
when the sample is separated (every exceeding run has a larger IM than every other run: the
likelihood grows without bound as beta -> 0); :func:`fit_lognormal` says so in ``status`` and
gives no curve rather than a meaningless one.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_lognormal", "probability", "grouped_counts"]


def probability(im, theta: float, beta: float) -> np.ndarray:
    """P(exceed | IM) of a lognormal fragility curve."""
    from scipy.stats import norm
    im = np.asarray(im, dtype=float)
    return norm.cdf(np.log(im / theta) / beta)


def _nll(params, lnim, y):
    from scipy.stats import norm
    mu, beta = params[0], params[1]
    z = (lnim - mu) / beta
    return -(np.sum(norm.logcdf(z[y])) + np.sum(norm.logsf(z[~y])))


def grouped_counts(im, exceeded) -> list[dict]:
    """Runs and exceedances at each distinct IM value (the points drawn beside a curve)."""
    im = np.asarray(im, dtype=float)
    y = np.asarray(exceeded, dtype=bool)
    out = []
    for v in np.unique(im):
        sel = im == v
        out.append(dict(im=float(v), n=int(sel.sum()), exceeded=int(y[sel].sum())))
    return out


def fit_lognormal(im, exceeded) -> dict:
    """Maximum-likelihood lognormal fragility of the runs (``im`` > 0, ``exceeded`` bools).

    Returns ``status`` ("ok", "none exceeded", "all exceeded", "separated", "too few runs"),
    ``n``, ``n_exceeded``, and with "ok" ``theta``, ``beta``, their standard errors
    ``se_ln_theta`` and ``se_beta`` (observed information) and ``loglik``.
    """
    from scipy.optimize import minimize
    im = np.asarray(im, dtype=float)
    y = np.asarray(exceeded, dtype=bool)
    if im.shape != y.shape or im.ndim != 1:
        raise ValueError("im and exceeded must be 1-D arrays of the same length")
    if not np.all(np.isfinite(im)) or np.any(im <= 0.0):
        raise ValueError("every intensity measure must be finite and > 0")
    out = dict(n=int(im.size), n_exceeded=int(y.sum()), theta=None, beta=None,
               se_ln_theta=None, se_beta=None, loglik=None)
    if im.size < 2:
        return dict(out, status="too few runs")
    if not y.any():
        return dict(out, status="none exceeded")
    if y.all():
        return dict(out, status="all exceeded")
    if im[y].min() > im[~y].max():
        return dict(out, status="separated")
    lnim = np.log(im)
    sd = float(np.std(lnim)) or 1.0
    # start from the moments of the two groups: mid-point of their mean ln IM, spread sd
    x0 = np.array([0.5 * (lnim[y].mean() + lnim[~y].mean()), max(sd, 0.05)])
    res = minimize(lambda p: _nll(np.array([p[0], math.exp(p[1])]), lnim, y),
                   np.array([x0[0], math.log(x0[1])]), method="Nelder-Mead",
                   options=dict(xatol=1e-10, fatol=1e-12, maxiter=20000))
    mu, beta = float(res.x[0]), float(math.exp(res.x[1]))
    # observed information in (mu, beta) by central differences
    p0 = np.array([mu, beta])
    h = np.array([1e-4 * max(1.0, abs(mu)), 1e-4 * beta])
    H = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            ei, ej = np.eye(2)[i] * h[i], np.eye(2)[j] * h[j]
            H[i, j] = (_nll(p0 + ei + ej, lnim, y) - _nll(p0 + ei - ej, lnim, y)
                       - _nll(p0 - ei + ej, lnim, y) + _nll(p0 - ei - ej, lnim, y)) \
                / (4.0 * h[i] * h[j])
    try:
        cov = np.linalg.inv(H)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.array([np.nan, np.nan])
    return dict(out, status="ok" if res.success else f"not converged: {res.message}",
                theta=math.exp(mu), beta=beta, se_ln_theta=float(se[0]), se_beta=float(se[1]),
                loglik=float(-res.fun))
