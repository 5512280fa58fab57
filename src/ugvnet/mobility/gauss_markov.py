r"""Gauss-Markov / Singer mobility with a Markov-chain command process (paper Eq. 1-3).

State :math:`\mathbf{x}_k = [x, \dot x, \ddot x, y, \dot y, \ddot y]^T` (m, m/s, m/s^2)
evolves as (Eq. 1)

.. math::  \mathbf{x}_k = A(T,\alpha)\mathbf{x}_{k-1} + B_u(T)\mathbf{u}_k + B_w(T)\mathbf{w}_k,
           \qquad \mathbf{w}_k \sim \mathcal N(0, \sigma_w^2 I_2)

with the matrices of Eq. 3 (per axis, the 2-D matrices are block diagonal):

.. math::  A = \begin{pmatrix}1 & T & T^2/2\\ 0 & 1 & T\\ 0 & 0 & \alpha\end{pmatrix},\quad
           B_u = \begin{pmatrix}T^2/2\\ T\\ 0\end{pmatrix},\quad
           B_w = \begin{pmatrix}T^2/2\\ T\\ 1\end{pmatrix}.

The command :math:`\mathbf{u}_k` enters the position and velocity rows only, the noise enters
all three. The command is a first-order Markov chain over 2-D acceleration levels (Mihaylova
et al. 2007, the model the paper adopts) or a scripted, piecewise-constant schedule (the §5.1
track with turns at 150 s and 200 s, :func:`section51_schedule`).

Beyond Eq. 3, two physical constraints are applied after every step (both optional):
the speed limit ``vmax`` (velocity scaled down to ``vmax`` keeping its direction) and a
bounded area with specular reflection at the walls (otherwise the velocity is a random walk
and a node drifts away from any base-station layout).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ugvnet.errors import InputError, require

#: The five command levels of Mihaylova et al. (m/s^2): straight, and four turns.
DEFAULT_LEVELS = ((0.0, 0.0), (3.5, 0.0), (0.0, 3.5), (0.0, -3.5), (-3.5, 0.0))

#: Initial true state of the §5.1 track, ``[x, vx, ax, y, vy, ay]`` (m, m/s, m/s^2): the
#: EKF's initial estimate of Eq. 9, used as the true start of the default track.
SECTION51_X0 = (3400.0, 5.0, 0.0, 8700.0, 8.0, 0.0)

#: State indices of the x and y position, velocity and acceleration.
POS_IDX = (0, 3)
VEL_IDX = (1, 4)
ACC_IDX = (2, 5)

Area = tuple[float, float, float, float]


def transition_matrix(T: float, alpha: float) -> np.ndarray:
    """A(T, alpha) of Eq. 3, shape (6, 6)."""
    block = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, alpha]])
    return np.kron(np.eye(2), block)


def command_gain(T: float) -> np.ndarray:
    """B_u(T) of Eq. 3, shape (6, 2): the command drives position and velocity only."""
    return np.kron(np.eye(2), np.array([[T * T / 2.0], [T], [0.0]]))


def noise_gain(T: float) -> np.ndarray:
    """B_w(T) of Eq. 3, shape (6, 2): the noise drives position, velocity and acceleration."""
    return np.kron(np.eye(2), np.array([[T * T / 2.0], [T], [1.0]]))


def validate_area(area: ArrayLike, field_name: str = "area") -> Area:
    """Return ``area`` as ``(xmin, xmax, ymin, ymax)`` floats (metres) or raise InputError."""
    try:
        xmin, xmax, ymin, ymax = (float(v) for v in area)  # type: ignore[union-attr, arg-type]
    except (TypeError, ValueError):
        raise InputError(field_name, area, "(xmin, xmax, ymin, ymax) in metres") from None
    require(
        bool(np.isfinite([xmin, xmax, ymin, ymax]).all()) and xmin < xmax and ymin < ymax,
        field_name,
        area,
        "finite (xmin, xmax, ymin, ymax) with xmin < xmax and ymin < ymax",
    )
    return (xmin, xmax, ymin, ymax)


@dataclass(frozen=True)
class MarkovCommand:
    """A first-order Markov chain over 2-D command levels.

    Parameters
    ----------
    levels:
        Command levels in m/s^2, shape ``(L, 2)``.
    transition:
        Row-stochastic transition matrix, shape ``(L, L)``; ``transition[i, j]`` is
        P(u_k = level j | u_{k-1} = level i).
    initial:
        Initial level probabilities, shape ``(L,)``.
    """

    levels: np.ndarray
    transition: np.ndarray
    initial: np.ndarray

    def __post_init__(self) -> None:
        lv = np.asarray(self.levels, dtype=float)
        tr = np.asarray(self.transition, dtype=float)
        init = np.asarray(self.initial, dtype=float)
        require(
            lv.ndim == 2 and lv.shape[1] == 2 and lv.shape[0] >= 1 and np.isfinite(lv).all(),
            "command.levels",
            self.levels,
            "finite 2-D levels in m/s^2, shape (L, 2) with L >= 1",
        )
        n = lv.shape[0]
        require(
            tr.shape == (n, n)
            and bool((tr >= 0).all())
            and bool(np.allclose(tr.sum(axis=1), 1.0, atol=1e-9)),
            "command.transition",
            self.transition,
            f"a row-stochastic ({n}, {n}) matrix (non-negative, rows summing to 1)",
        )
        require(
            init.shape == (n,)
            and bool((init >= 0).all())
            and bool(np.isclose(init.sum(), 1.0, atol=1e-9)),
            "command.initial",
            self.initial,
            f"{n} non-negative probabilities summing to 1",
        )
        object.__setattr__(self, "levels", lv)
        object.__setattr__(self, "transition", tr)
        object.__setattr__(self, "initial", init)

    @classmethod
    def uniform_switching(
        cls,
        levels: ArrayLike = DEFAULT_LEVELS,
        p_stay: float = 0.8,
        initial: ArrayLike | None = None,
    ) -> MarkovCommand:
        """Chain with p_ii = p_stay and the rest spread evenly.

        With the five default levels and ``p_stay = 0.8`` this is the paper's chain:
        p_ij = 0.05 for i != j, uniform initial distribution 1/5.
        """
        require(0.0 <= p_stay <= 1.0, "command.p_stay", p_stay, "a probability in [0, 1]")
        lv = np.asarray(levels, dtype=float)
        n = lv.shape[0] if lv.ndim == 2 else 0
        if n == 1:
            trans = np.ones((1, 1))
        else:
            trans = np.full((n, n), (1.0 - p_stay) / max(n - 1, 1))
            np.fill_diagonal(trans, p_stay)
        init = np.full(n, 1.0 / max(n, 1)) if initial is None else np.asarray(initial, float)
        return cls(lv, trans, init)

    @property
    def n_levels(self) -> int:
        return int(self.levels.shape[0])

    def stationary(self) -> np.ndarray:
        """Stationary distribution pi with pi P = pi, shape (L,)."""
        vals, vecs = np.linalg.eig(self.transition.T)
        pi = np.real(vecs[:, np.argmin(np.abs(vals - 1.0))])
        return pi / pi.sum()

    def mean(self) -> np.ndarray:
        """Stationary mean command (m/s^2), shape (2,)."""
        return self.stationary() @ self.levels

    def covariance(self) -> np.ndarray:
        """Stationary covariance of the command ((m/s^2)^2), shape (2, 2)."""
        pi = self.stationary()
        d = self.levels - pi @ self.levels
        return (d * pi[:, None]).T @ d

    def mean_sojourn_steps(self) -> np.ndarray:
        """Expected number of consecutive steps spent in each level, 1 / (1 - p_ii), (L,)."""
        stay = np.diag(self.transition)
        with np.errstate(divide="ignore"):
            return np.where(stay < 1.0, 1.0 / (1.0 - stay), np.inf)

    def sample_indices(self, rng: np.random.Generator, runs: int, steps: int) -> np.ndarray:
        """Level indices for ``runs`` independent chains of ``steps`` samples, shape (R, K).

        Column 0 is drawn from ``initial``, column k from row ``idx[:, k-1]`` of
        ``transition``. Vectorised over runs (the loop is over steps only): one uniform draw
        per (run, step) and an inverse-CDF lookup, i.e. the index is the number of CDF
        entries ``<= u``.
        """
        cdf = np.cumsum(self.transition, axis=1)
        cdf[:, -1] = 1.0  # guard against round-off: u < 1 always lands on a valid level
        init_cdf = np.cumsum(self.initial)
        init_cdf[-1] = 1.0
        u = rng.random((runs, steps))
        idx = np.empty((runs, steps), dtype=np.int64)
        if steps == 0:
            return idx
        idx[:, 0] = np.searchsorted(init_cdf, u[:, 0], side="right")
        for k in range(1, steps):
            rows = cdf[idx[:, k - 1]]
            idx[:, k] = (u[:, k, None] >= rows).sum(axis=1)
        return np.minimum(idx, self.n_levels - 1)


@dataclass(frozen=True)
class ScriptedCommand:
    """A deterministic, piecewise-constant command schedule.

    ``levels[i]`` (m/s^2) applies from ``switch_times_s[i]`` until the next switch; before the
    first switch the command is zero. Step k of Eq. 1 (from time (k-1)T to kT) uses the level
    in force at the *start* of the step, t = (k-1)T, so a switch at t0 first changes the
    state at the first sample after t0. Used to reproduce the paper's §5.1 track
    (:func:`section51_schedule`).
    """

    switch_times_s: tuple[float, ...]
    levels: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        times = np.asarray(self.switch_times_s, dtype=float)
        lv = np.asarray(self.levels, dtype=float)
        require(
            times.ndim == 1 and bool(np.isfinite(times).all()),
            "command.switch_times_s",
            self.switch_times_s,
            "a list of finite times in seconds",
        )
        require(
            times.size < 2 or bool((np.diff(times) > 0).all()),
            "command.switch_times_s",
            self.switch_times_s,
            "strictly increasing times",
        )
        require(
            lv.shape == (times.size, 2) or (times.size == 0 and lv.size == 0),
            "command.levels",
            self.levels,
            f"one (ux, uy) pair in m/s^2 per switch time ({times.size})",
        )

    def commands(self, T: float, steps: int) -> np.ndarray:
        """Command u_k for k = 1..steps, shape (steps, 2): the level in force at (k-1)T."""
        t_start = T * np.arange(steps)
        out = np.zeros((steps, 2))
        if len(self.switch_times_s) == 0:
            return out
        times = np.asarray(self.switch_times_s, dtype=float)
        lv = np.asarray(self.levels, dtype=float)
        # Small tolerance so that a switch at exactly k*T is not lost to round-off in k*T.
        which = np.searchsorted(times, t_start + 1e-9 * T, side="right") - 1
        active = which >= 0
        out[active] = lv[which[active]]
        return out


def section51_schedule(
    turn_times_s: tuple[float, ...] = (150.0, 200.0),
    turn_levels: tuple[tuple[float, float], ...] = ((0.0, -3.5), (-3.5, 0.0)),
    turn_duration_s: float = 4.0,
) -> ScriptedCommand:
    """The default command schedule of the paper's §5.1 track.

    The paper says only that the command "includes two turns, once at 150 secs and once at
    200 secs" and that it takes the values -3.5, 0, 3.5 m/s^2. Our reading: straight motion
    (u = 0) except for two turns, each one command level held for ``turn_duration_s``.
    From the Eq. 9 velocity (5, 8) m/s the defaults give (noise-free): a right turn at 150 s
    to (5, -6) m/s and a second right turn at 200 s to (-9, -6) m/s; about 2.9 km of track
    inside the box x in [3400, 4430] m, y in [8700, 9900] m over 300 s.
    """
    require(turn_duration_s > 0, "command.turn_duration_s", turn_duration_s, "> 0 seconds")
    require(
        len(turn_times_s) == len(turn_levels),
        "command.turn_levels",
        turn_levels,
        f"one level per turn time ({len(turn_times_s)})",
    )
    times: list[float] = []
    levels: list[tuple[float, float]] = []
    for t0, lv in zip(turn_times_s, turn_levels, strict=True):
        require(
            not times or t0 >= times[-1],
            "command.turn_times_s",
            turn_times_s,
            f"increasing times at least {turn_duration_s} s apart",
        )
        times += [float(t0), float(t0) + turn_duration_s]
        levels += [(float(lv[0]), float(lv[1])), (0.0, 0.0)]
    return ScriptedCommand(tuple(times), tuple(levels))


@dataclass(frozen=True)
class Trajectories:
    """Realizations of the Gauss-Markov model.

    Attributes
    ----------
    states:
        True states, shape ``(R, K+1, 6)``; ``states[:, 0]`` is x_0.
    commands:
        Commands u_k for k = 1..K in m/s^2, shape ``(R, K, 2)``.
    T:
        Sampling period in seconds.
    """

    states: np.ndarray
    commands: np.ndarray
    T: float

    @property
    def times_s(self) -> np.ndarray:
        """Sample times k*T, shape (K+1,)."""
        return self.T * np.arange(self.states.shape[1])

    @property
    def positions_m(self) -> np.ndarray:
        """Positions (x, y), shape ``(R, K+1, 2)``."""
        return self.states[..., list(POS_IDX)]

    @property
    def velocities_mps(self) -> np.ndarray:
        """Velocities (vx, vy), shape ``(R, K+1, 2)``."""
        return self.states[..., list(VEL_IDX)]


@dataclass(frozen=True)
class GaussMarkovModel:
    """The 6-state motion model of Eq. 1-3.

    Parameters
    ----------
    T: sampling period (s), > 0. alpha: the A(T, alpha) coefficient of Eq. 3 in [0, 1].
    sigma_w: standard deviation of w_k (m/s^2), >= 0. vmax: speed limit (m/s) or None; after
    each step a velocity faster than vmax is scaled to vmax, keeping its direction.
    area: optional ``(xmin, xmax, ymin, ymax)`` in metres; a node leaving it is reflected back
    (position mirrored in the wall, velocity and acceleration component normal to the wall
    negated). command: the Markov command chain used when no commands are given.
    """

    T: float = 0.5
    alpha: float = 0.6
    sigma_w: float = 0.5
    vmax: float | None = 45.0
    area: Area | None = None
    command: MarkovCommand = field(default_factory=MarkovCommand.uniform_switching)

    def __post_init__(self) -> None:
        require(np.isfinite(self.T) and self.T > 0, "mobility.T", self.T, "a period > 0 s")
        require(0.0 <= self.alpha <= 1.0, "mobility.alpha", self.alpha, "a value in [0, 1]")
        require(
            np.isfinite(self.sigma_w) and self.sigma_w >= 0,
            "mobility.sigma_w",
            self.sigma_w,
            "a standard deviation >= 0 m/s^2",
        )
        require(
            self.vmax is None or (np.isfinite(self.vmax) and self.vmax > 0),
            "mobility.vmax",
            self.vmax,
            "a speed > 0 m/s, or None for no limit",
        )
        if self.area is not None:
            object.__setattr__(self, "area", validate_area(self.area, "mobility.area"))

    @property
    def A(self) -> np.ndarray:
        return transition_matrix(self.T, self.alpha)

    @property
    def B_u(self) -> np.ndarray:
        return command_gain(self.T)

    @property
    def B_w(self) -> np.ndarray:
        return noise_gain(self.T)

    @property
    def Q(self) -> np.ndarray:
        """Process-noise covariance in state space, B_w sigma_w^2 B_w^T (rank 2)."""
        return self.sigma_w**2 * self.B_w @ self.B_w.T

    def steps_for(self, duration_s: float) -> int:
        """Number of steps K that cover ``duration_s`` seconds, ceil(duration / T)."""
        return int(np.ceil(duration_s / self.T - 1e-9))

    def simulate(
        self,
        rng: np.random.Generator,
        runs: int,
        steps: int,
        x0: np.ndarray,
        commands: np.ndarray | ScriptedCommand | None = None,
    ) -> Trajectories:
        """Generate ``runs`` realizations of ``steps`` steps in one vectorised call.

        Parameters
        ----------
        rng: the only source of randomness (commands, then noise).
        runs, steps: R >= 1 realizations of K >= 0 steps.
        x0: initial state(s), shape ``(6,)`` or ``(R, 6)``.
        commands: optional fixed commands, shape ``(K, 2)`` or ``(R, K, 2)``, or a
            :class:`ScriptedCommand`; when omitted the Markov chain is sampled.

        Returns
        -------
        Trajectories with ``states`` of shape ``(R, K+1, 6)`` and ``commands`` ``(R, K, 2)``.
        """
        require(int(runs) == runs and runs >= 1, "runs", runs, "an integer >= 1")
        require(int(steps) == steps and steps >= 0, "steps", steps, "an integer >= 0")
        runs, steps = int(runs), int(steps)
        x0 = np.broadcast_to(np.asarray(x0, dtype=float), (runs, 6))
        if commands is None:
            idx = self.command.sample_indices(rng, runs, steps)
            u = self.command.levels[idx]
        else:
            if isinstance(commands, ScriptedCommand):
                commands = commands.commands(self.T, steps)
            u = np.broadcast_to(np.asarray(commands, dtype=float), (runs, steps, 2)).copy()
        w = rng.standard_normal((runs, steps, 2)) * self.sigma_w
        A, Bu, Bw = self.A, self.B_u, self.B_w
        states = np.empty((runs, steps + 1, 6))
        states[:, 0] = x0
        x = x0.copy()
        for k in range(steps):
            x = x @ A.T + u[:, k] @ Bu.T + w[:, k] @ Bw.T
            if self.vmax is not None:
                clip_speed(x, self.vmax)
            if self.area is not None:
                _reflect(x, self.area)
            states[:, k + 1] = x
        return Trajectories(states=states, commands=u, T=self.T)


def clip_speed(x: np.ndarray, vmax: float) -> None:
    """Scale, in place, velocities of states ``x`` (R, 6) faster than ``vmax`` down to
    ``vmax``, keeping their direction."""
    speed = np.hypot(x[:, VEL_IDX[0]], x[:, VEL_IDX[1]])
    scale = np.where(speed > vmax, vmax / np.maximum(speed, 1e-300), 1.0)
    x[:, VEL_IDX[0]] *= scale
    x[:, VEL_IDX[1]] *= scale


def _reflect(x: np.ndarray, area: Area) -> None:
    """Mirror positions of states ``x`` (R, 6) that left the area back inside, in place.

    Specular reflection: the position is mirrored in the wall it crossed and the velocity
    and acceleration components normal to that wall are negated. The final clip only matters
    for an overshoot larger than the area itself (not reachable with vmax * T << area).
    """
    for pos, lo, hi in ((POS_IDX[0], area[0], area[1]), (POS_IDX[1], area[2], area[3])):
        low = x[:, pos] < lo
        high = x[:, pos] > hi
        x[low, pos] = 2 * lo - x[low, pos]
        x[high, pos] = 2 * hi - x[high, pos]
        out = low | high
        x[out, pos + 1] *= -1.0
        x[out, pos + 2] *= -1.0
        np.clip(x[:, pos], lo, hi, out=x[:, pos])
