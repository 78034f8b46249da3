"""Surrogates of a time-domain index over the unit cube of sampled parameters, scored by
k-fold cross-validation, with the learning curve that shows whether more runs would help.

The regressors are scikit-learn's (a well-kept library rather than hand-written fits):
- ``gp``: GaussianProcessRegressor, constant x Matérn 5/2 kernel with one length scale per
  parameter (ARD) plus white noise, hyper-parameters by marginal likelihood (2 restarts);
- ``svr``: SVR with an RBF kernel on the standardised output, C, gamma and epsilon by an
  inner 3-fold grid search (seed 002 §2.3 used an SVR with a radial kernel);
- ``quadratic``: a full quadratic response surface by least squares (numpy; the
  baseline every surrogate must beat).

A surrogate's Sobol indices are only as good as its fit. :data:`Q2_MIN` is the
cross-validated Q² below which the study withholds them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVR

# Assumed: a surrogate that explains less than 80 % of the held-out variance gives
# indices no one should act on (the bar; seed 002 states no threshold). The
# report withholds indices below it and says why.
Q2_MIN = 0.8


class QuadraticSurface:
    """Full quadratic response surface in the unit-cube inputs (least squares)."""

    name = "quadratic response surface"

    def _features(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        n, d = X.shape
        cols = [np.ones(n)] + [X[:, i] for i in range(d)]
        cols += [X[:, i] * X[:, j] for i in range(d) for j in range(i, d)]
        return np.column_stack(cols)

    def fit(self, X: np.ndarray, y: np.ndarray) -> QuadraticSurface:
        F = self._features(X)
        self.coef_, *_ = np.linalg.lstsq(F, np.asarray(y, float), rcond=None)
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self._features(X) @ self.coef_


class GaussianProcess:
    """scikit-learn's GaussianProcessRegressor: constant x Matérn 5/2 (ARD) + white noise."""

    name = "Gaussian process (Matérn 5/2, ARD; scikit-learn)"

    def __init__(self, restarts: int = 2, seed: int = 0) -> None:
        self.restarts = restarts
        self.seed = seed

    def fit(self, X: np.ndarray, y: np.ndarray) -> GaussianProcess:
        X = np.atleast_2d(np.asarray(X, float))
        d = X.shape[1]
        kernel = ConstantKernel(1.0) * Matern(
            length_scale=np.full(d, 0.5), length_scale_bounds=(0.03, 30.0), nu=2.5
        ) + WhiteKernel(1e-2, noise_level_bounds=(1e-8, 1.0))
        self.model_ = GaussianProcessRegressor(
            kernel, normalize_y=True, n_restarts_optimizer=self.restarts, random_state=self.seed
        )
        with warnings.catch_warnings():  # a length scale at its bound: that input is inert
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model_.fit(X, np.asarray(y, float))
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.model_.predict(np.atleast_2d(np.asarray(X, float)))


class SupportVectorRegression:
    """scikit-learn's SVR (RBF kernel) on the standardised output, seed 002's surrogate."""

    name = "support vector regression (RBF; scikit-learn)"
    GRID = {"svr__C": [1.0, 10.0, 100.0], "svr__gamma": [0.05, 0.2, 0.5, 2.0],
            "svr__epsilon": [0.01, 0.05]}  # fmt: skip

    def fit(self, X: np.ndarray, y: np.ndarray) -> SupportVectorRegression:
        y = np.asarray(y, float)
        self.mu_, self.sd_ = float(y.mean()), float(y.std() or 1.0)
        search = GridSearchCV(make_pipeline(StandardScaler(), SVR(kernel="rbf")), self.GRID, cv=3)
        self.model_ = search.fit(np.atleast_2d(X), (y - self.mu_) / self.sd_)
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.mu_ + self.sd_ * self.model_.predict(np.atleast_2d(X))


SURROGATES: dict[str, Callable[[], object]] = {
    "gp": GaussianProcess,
    "svr": SupportVectorRegression,
    "quadratic": QuadraticSurface,
}


@dataclass
class CrossValidation:
    surrogate: str
    folds: int
    q2: float  # 1 − PRESS/SS (1 = perfect, ≤ 0 = no better than the mean)
    rmse: float
    predictions: np.ndarray


def cross_validate(
    make: Callable[[], object], X: np.ndarray, y: np.ndarray, folds: int = 5, seed: int = 0
) -> CrossValidation:
    """k-fold cross-validation (shuffled folds): Q² and RMSE of the held-out predictions."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    n = len(y)
    folds = min(folds, n)
    idx = np.random.default_rng(seed).permutation(n)
    pred = np.empty(n)
    for f in range(folds):
        test = idx[f::folds]
        train = np.setdiff1d(idx, test)
        pred[test] = make().fit(X[train], y[train]).predict(X[test])
    ss = float(((y - y.mean()) ** 2).sum())
    press = float(((y - pred) ** 2).sum())
    name = getattr(make(), "name", str(make))
    return CrossValidation(
        name, folds, 1 - press / ss if ss > 0 else math.nan, math.sqrt(press / n), pred
    )


def learning_curve(
    make: Callable[[], object],
    X: np.ndarray,
    y: np.ndarray,
    sizes: Sequence[int],
    folds: int = 5,
    seed: int = 0,
) -> list[tuple[int, float]]:
    """Cross-validated Q² on the first n points of a random order of the design, for each
    n of ``sizes`` (nested subsets): a curve still rising at the largest n says more runs
    would sharpen the surrogate; a flat one, that its error is the response's own."""
    order = np.random.default_rng(seed).permutation(len(y))
    out = []
    for n in sorted({int(s) for s in sizes if 2 * folds <= s <= len(y)}):
        sub = order[:n]
        out.append((n, cross_validate(make, X[sub], y[sub], folds, seed).q2))
    return out
