r"""RSSI from fixed base stations: log-distance path loss plus log-normal shadowing (Eq. 5).

.. math::  z_{k,i} = z_{0,i} - 10\,\eta\,\log_{10} d_{k,i}(\mathbf x_k) + v_{k,i},
           \qquad v_{k,i} \sim \mathcal N(0, \sigma_v^2)

The Jacobian of Eq. 6 is analytic:
:math:`\partial h_i/\partial x = -\frac{10\eta}{\ln 10}\,\frac{x - a_i}{d_i^2}` (and likewise
for y); h does not depend on velocity or acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ugvnet.errors import require

#: State indices of the x and y positions in the 6-state vector.
POS = (0, 3)


@dataclass(frozen=True)
class RssiSensor:
    """RSSI measurement model for M base stations.

    Parameters
    ----------
    stations_m: base-station coordinates, shape ``(M, 2)``.
    z0_db: per-station transmit constant z_{0,i} (dB), shape ``(M,)``.
    eta: path-loss slope index.
    sigma_v_db: shadowing standard deviation (dB).
    p_miss: probability that one station's measurement is missing at one step.
    min_distance_m: distances are floored at this value, so a node on top of a station does
        not produce inf/NaN (h is flat, and its Jacobian zero, inside the floor).
    """

    stations_m: np.ndarray
    z0_db: np.ndarray
    eta: float = 3.0
    sigma_v_db: float = 4.0
    p_miss: float = 0.0
    min_distance_m: float = 1.0

    def __post_init__(self) -> None:
        st = np.asarray(self.stations_m, dtype=float)
        z0 = np.asarray(self.z0_db, dtype=float)
        require(
            st.ndim == 2 and st.shape[1] == 2 and st.shape[0] >= 1 and bool(np.isfinite(st).all()),
            "sensing.stations",
            self.stations_m,
            "finite (x, y) station coordinates in metres, shape (M, 2)",
        )
        require(
            z0.shape == (st.shape[0],) and bool(np.isfinite(z0).all()),
            "sensing.z0_db",
            self.z0_db,
            f"one finite z0 in dB per station ({st.shape[0]})",
        )
        require(self.eta > 0, "sensing.eta", self.eta, "a path-loss slope index > 0")
        require(self.sigma_v_db >= 0, "sensing.sigma_v_db", self.sigma_v_db, ">= 0 dB")
        require(0.0 <= self.p_miss < 1.0, "sensing.p_miss", self.p_miss, "a probability in [0, 1)")
        require(self.min_distance_m > 0, "sensing.min_distance_m", self.min_distance_m, "> 0 m")
        object.__setattr__(self, "stations_m", st)
        object.__setattr__(self, "z0_db", z0)

    @classmethod
    def create(cls, stations_m: ArrayLike, z0_db: ArrayLike = 90.0, **kwargs: float) -> RssiSensor:
        """Sensor for stations ``(M, 2)`` with a common or per-station z0 (dB); ``kwargs``
        are the other fields (eta, sigma_v_db, p_miss, min_distance_m)."""
        st = np.asarray(stations_m, dtype=float).reshape(-1, 2)
        z0 = np.broadcast_to(np.asarray(z0_db, dtype=float), (st.shape[0],)).copy()
        return cls(stations_m=st, z0_db=z0, **kwargs)

    @property
    def dim(self) -> int:
        """Number of measurement components M."""
        return int(self.stations_m.shape[0])

    @property
    def noise_cov(self) -> np.ndarray:
        """Measurement-noise covariance R = sigma_v^2 I, shape (M, M)."""
        return self.sigma_v_db**2 * np.eye(self.dim)

    def _offsets(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        dx = x[..., None, POS[0]] - self.stations_m[:, 0]
        dy = x[..., None, POS[1]] - self.stations_m[:, 1]
        d2 = dx * dx + dy * dy
        return dx, dy, d2

    def h(self, x: np.ndarray) -> np.ndarray:
        """Noise-free RSSI for states ``x`` of shape (..., 6); returns (..., M) in dB."""
        _, _, d2 = self._offsets(x)
        d2 = np.maximum(d2, self.min_distance_m**2)
        return self.z0_db - 5.0 * self.eta * np.log10(d2)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Analytic Jacobian dh/dx (Eq. 6) at states (..., 6); returns (..., M, 6)."""
        dx, dy, d2 = self._offsets(x)
        inside = d2 < self.min_distance_m**2
        k = -10.0 * self.eta / math.log(10.0)
        scale = np.where(inside, 0.0, k / np.maximum(d2, self.min_distance_m**2))
        H = np.zeros((*dx.shape, 6))
        H[..., POS[0]] = scale * dx
        H[..., POS[1]] = scale * dy
        return H

    @property
    def jacobian_columns(self) -> tuple[int, int]:
        """The Jacobian's non-zero state columns: the x and y positions (``POS``)."""
        return POS

    def h_and_jacobian_columns(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h and the Jacobian's position columns at states ``x`` (6, B), batch last.

        Returns h (M, B) in dB and (dh/dx, dh/dy) (2, M, B) in dB/m: the values of :meth:`h`
        and of :meth:`jacobian`'s columns ``POS`` for the states ``x.T``, bit for bit (the
        same element-wise operations), from one set of station offsets. What the EKF's
        reduced update calls at every step.
        """
        x = np.asarray(x, dtype=float)
        dx = x[POS[0]] - self.stations_m[:, 0, None]  # (M, B)
        dy = x[POS[1]] - self.stations_m[:, 1, None]
        d2 = dx * dx + dy * dy
        floor2 = self.min_distance_m**2
        inside = d2 < floor2
        d2 = np.maximum(d2, floor2, out=d2)
        h = self.z0_db[:, None] - 5.0 * self.eta * np.log10(d2)
        scale = np.divide(-10.0 * self.eta / math.log(10.0), d2, out=d2)
        if inside.any():  # inside the floor h is flat: a zero Jacobian row
            scale[inside] = 0.0
        cols = np.empty((2, *dx.shape))
        np.multiply(scale, dx, out=cols[0])
        np.multiply(scale, dy, out=cols[1])
        return h, cols

    def measure(
        self,
        rng: np.random.Generator,
        states: np.ndarray,
        miss_rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Noisy RSSI for true states of shape (..., 6); returns (..., M).

        Missing measurements (probability ``p_miss`` each) are NaN; estimators skip them.
        The noise comes from ``rng``; the misses from ``miss_rng``, by default ``rng`` after
        the noise. (A separate miss stream lets a caller measure realizations in chunks
        with the draws of one call: see :func:`ugvnet.estimation.study.simulate_chunks`.)
        """
        z = self.h(states)
        z = z + self.sigma_v_db * rng.standard_normal(z.shape)
        if self.p_miss > 0.0:
            misses = rng if miss_rng is None else miss_rng
            z[misses.random(z.shape) < self.p_miss] = np.nan
        return z
