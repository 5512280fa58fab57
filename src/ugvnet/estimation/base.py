r"""The estimator interface shared by every filter.

Shapes: ``B`` is the batch (Monte Carlo realizations, or nodes of a network), ``n`` the state
dimension, ``m`` the measurement dimension, ``K`` the number of measurement steps.

Time convention: measurement ``z[:, k]`` (k = 0..K-1) is taken at time (k+1) T, after the
state has moved from x_k to x_{k+1}; the filter starts from x(0|0), P(0|0). A missing
measurement component is NaN and is skipped (not zero-filled).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


class MeasurementModel(Protocol):
    """z = h(x) + v, v ~ N(0, noise_cov)."""

    @property
    def dim(self) -> int: ...

    @property
    def noise_cov(self) -> np.ndarray: ...

    def h(self, x: np.ndarray) -> np.ndarray:
        """(..., n) -> (..., m)"""

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """(..., n) -> (..., m, n)"""


@runtime_checkable
class ColumnJacobianModel(MeasurementModel, Protocol):
    """A measurement model whose Jacobian is zero outside a few fixed state columns, and which
    evaluates h and those columns together with the batch axis last.

    An RSSI or range sensor sees only the x and y positions: ``jacobian_columns`` = (0, 3)
    for the UGV state. The EKF's reduced update uses :meth:`h_and_jacobian_columns` (one
    pass over the station offsets, no (B, m, n) Jacobian, no search for its non-zero
    columns); ``h`` and ``jacobian`` stay the reference.
    """

    @property
    def jacobian_columns(self) -> tuple[int, ...]:
        """State indices of the Jacobian's columns that may be non-zero (all others are zero
        at every state)."""

    def h_and_jacobian_columns(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States x (n, B), batch last -> h(x) (m, B) and the Jacobian's columns
        ``jacobian_columns`` (c, m, B), each equal bit for bit to what ``h`` and ``jacobian``
        give for the states x.T."""


@dataclass(frozen=True)
class LinearTransition:
    r"""x_k = F x_{k-1} + G u_k + offset + noise, noise ~ N(0, Q).

    ``G`` is None when the model has no known input. ``offset`` carries the mean of an
    unknown command that is folded into the noise (see
    :func:`ugvnet.estimation.models.gauss_markov_transition`).
    """

    F: np.ndarray
    Q: np.ndarray
    G: np.ndarray | None = None
    offset: np.ndarray | None = None

    @property
    def dim(self) -> int:
        return int(self.F.shape[0])

    def predict_mean(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Propagate means of shape (B, n); ``u`` of shape (B, c) when G is set."""
        out = x @ self.F.T
        if self.G is not None and u is not None:
            out = out + u @ self.G.T
        if self.offset is not None:
            out = out + self.offset
        return out


@dataclass
class StepOutput:
    """One filter step for a batch: prior (predicted) and posterior moments, innovations.

    x_prior, x_post: (B, n). P_prior, P_post: (B, n, n). innovation: (B, m), NaN where the
    measurement was missing. S: innovation covariance (B, m, m) computed for all components.
    """

    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    innovation: np.ndarray
    S: np.ndarray


@dataclass
class FilterResult:
    """Outputs of a filter over K steps for R realizations.

    x_prior, x_post: (R, K, n). P_prior, P_post: (R, K, n, n). innovations: (R, K, m) with
    NaN for missing components. S: (R, K, m, m). Index k holds time (k+1) T.
    """

    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    innovations: np.ndarray
    S: np.ndarray
    x0: np.ndarray
    P0: np.ndarray

    @classmethod
    def stack(cls, steps: list[StepOutput], x0: np.ndarray, P0: np.ndarray) -> FilterResult:
        def col(name: str) -> np.ndarray:
            return np.stack([getattr(s, name) for s in steps], axis=1)

        return cls(
            x_prior=col("x_prior"),
            P_prior=col("P_prior"),
            x_post=col("x_post"),
            P_post=col("P_post"),
            innovations=col("innovation"),
            S=col("S"),
            x0=x0,
            P0=P0,
        )


class Estimator(ABC):
    """A recursive Bayesian filter, batched over B independent problems.

    Subclasses implement :meth:`initial_state` and :meth:`step`; :meth:`run` loops over
    time only (never over the batch). The filter state object is opaque to callers
    (moments for Kalman filters, particles for particle filters).
    """

    name: str = "estimator"

    @abstractmethod
    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> Any:
        """Filter state for ``batch`` problems from x(0|0) (n,) or (B, n) and P(0|0)."""

    @abstractmethod
    def step(
        self, state: Any, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[Any, StepOutput]:
        """Predict with command ``u`` (B, c) (or None), update with ``z`` (B, m)."""

    def run(
        self,
        z: np.ndarray,
        x0: np.ndarray,
        P0: np.ndarray,
        commands: np.ndarray | None = None,
    ) -> FilterResult:
        """Filter measurements ``z`` (R, K, m); ``commands`` (R, K, c) or None."""
        z = np.asarray(z, dtype=float)
        R, K = z.shape[:2]
        state = self.initial_state(x0, P0, R)
        steps: list[StepOutput] = []
        for k in range(K):
            u = None if commands is None else commands[:, k]
            state, out = self.step(state, z[:, k], u)
            steps.append(out)
        x0b = np.broadcast_to(np.asarray(x0, dtype=float), (R, np.shape(x0)[-1])).copy()
        return FilterResult.stack(steps, x0b, np.asarray(P0, dtype=float))
