"""Reception models: who receives a frame, given distances from the sender.

Each model decides, for a vector of receiver distances, which receptions succeed; draws
(one per receiver, vectorised) come from the generator the simulator passes in.

Unit disk
    received iff ``d <= R``.

Log-distance path loss with Rician fading
    Received power in dBm at distance ``d`` with fading power gain ``g`` (``E[g] = 1``):

    .. math:: P_r(d) = P_t - PL(d_0) - 10\\,n\\,\\log_{10}(d / d_0) + 10\\log_{10} g,
              \\qquad PL(d_0) = 20\\log_{10}(4\\pi d_0 / \\lambda)

    The receive threshold is calibrated to the fade-free power at the nominal range,
    :math:`P_{th} = P_r(R)|_{g=1}`, so without fading the range is exactly ``R``. A reception
    succeeds iff :math:`P_r(d) \\ge P_{th}`, i.e. iff :math:`g \\ge (d/R)^n` (transmit power,
    reference loss and frequency cancel). The gain is :math:`g = |h|^2` with
    :math:`h = \\sqrt{K/(K+1)} + \\sqrt{1/(K+1)}\\,\\mathcal{CN}(0, 1)` (K = 0 is Rayleigh,
    K -> infinity the unit disk).

    Because ``g`` is unbounded, a frame may be received beyond ``R``. Candidates are
    searched up to ``candidate_radius_m = R * g_max^(1/n)`` where ``P(g > g_max) = 1e-6``
    (from the non-central chi-square law of ``2 (K+1) g``); farther receptions, rarer than
    one in a million per candidate, are ignored.

Models are found by name in entry-point group ``ugvnet.channels``
(:mod:`ugvnet.netsim.channel_registry`); an entry point names a function
``(ChannelConfig) -> Channel`` such as :func:`build_rician`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from scipy import stats

from ugvnet.netsim.channel_registry import CHANNEL_REGISTRY
from ugvnet.netsim.config import ChannelConfig

#: Tail probability of the fading gain beyond which receivers are not searched.
FADING_TAIL_PROBABILITY = 1e-6


class Channel(ABC):
    """Decides which receptions of one transmission succeed."""

    range_m: float
    #: Farthest distance at which a reception can succeed (neighbour search radius).
    candidate_radius_m: float
    #: True when decisions need random draws (the unit disk needs none).
    random: bool

    @abstractmethod
    def receive_mask(self, distances_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Boolean mask, same shape as ``distances_m``: which receptions succeed."""


class UnitDiskChannel(Channel):
    """Received iff the distance is at most ``range_m``. For a PHY that sums powers
    (:mod:`ugvnet.netsim.phy.sinr`) a frame arrives with ``tx_power_dbm`` within range and
    with nothing beyond (as ns-3's ``RangePropagationLossModel``)."""

    random = False

    def __init__(self, range_m: float, tx_power_dbm: float = 20.0) -> None:
        self.range_m = float(range_m)
        self.tx_power_dbm = float(tx_power_dbm)
        self.candidate_radius_m = self.range_m

    def receive_mask(self, distances_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return distances_m <= self.range_m


class RicianChannel(Channel):
    """Log-distance path loss with Rician fading, threshold calibrated to ``range_m``."""

    random = True

    def __init__(
        self,
        range_m: float,
        k_factor: float,
        path_loss_exponent: float,
        tx_power_dbm: float = 20.0,
        frequency_hz: float = 2.412e9,
        reference_distance_m: float = 1.0,
    ) -> None:
        self.range_m = float(range_m)
        self.k_factor = float(k_factor)
        self.path_loss_exponent = float(path_loss_exponent)
        self.tx_power_dbm = float(tx_power_dbm)
        self.reference_distance_m = float(reference_distance_m)
        wavelength_m = 299_792_458.0 / float(frequency_hz)
        self.reference_loss_db = 20.0 * math.log10(
            4.0 * math.pi * reference_distance_m / wavelength_m
        )
        self.threshold_dbm = self.received_power_dbm(self.range_m)
        k = self.k_factor
        g_max = stats.ncx2.isf(FADING_TAIL_PROBABILITY, 2, 2.0 * k) / (2.0 * (k + 1.0))
        self.gain_max = float(g_max)
        self.candidate_radius_m = self.range_m * max(1.0, self.gain_max) ** (
            1.0 / self.path_loss_exponent
        )
        self._los = math.sqrt(k / (k + 1.0))
        self._scatter = math.sqrt(1.0 / (2.0 * (k + 1.0)))  # per real/imaginary component

    def received_power_dbm(self, distance_m: np.ndarray | float, gain: np.ndarray | float = 1.0):
        """Received power in dBm at ``distance_m`` with fading power gain ``gain``."""
        d = np.maximum(np.asarray(distance_m, dtype=float), 1e-9)
        return (
            self.tx_power_dbm
            - self.reference_loss_db
            - 10.0 * self.path_loss_exponent * np.log10(d / self.reference_distance_m)
            + 10.0 * np.log10(gain)
        )

    def fading_gain(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` independent Rician power gains with unit mean."""
        # One draw call for both components: a Generator's standard normals come one at a
        # time from the stream, so these are the real parts' ``size`` values then the
        # imaginary parts' (what two calls of ``size`` give; tests/netsim/test_channel.py).
        # Then, in place, the same operations: re = los + scatter x, im = scatter y,
        # re * re + im * im (both squares in one call over the whole buffer).
        scattered = rng.standard_normal(2 * size)
        scattered *= self._scatter
        re = scattered[:size]
        re += self._los
        np.square(scattered, out=scattered)  # re * re and im * im in one call
        re += scattered[size:]
        return re

    def receive_mask(self, distances_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        gain = self.fading_gain(rng, distances_m.size)
        # P_r(d, g) >= P_th  <=>  g >= (d / R)^n   (docs above)
        return gain >= (distances_m / self.range_m) ** self.path_loss_exponent


def build_unit_disk(config: ChannelConfig) -> Channel:
    """The ``unit-disk`` channel of a configuration."""
    return UnitDiskChannel(config.range_m, config.tx_power_dbm)


def build_rician(config: ChannelConfig) -> Channel:
    """The ``rician`` channel of a configuration."""
    return RicianChannel(
        config.range_m,
        config.k_factor,
        config.path_loss_exponent,
        config.tx_power_dbm,
        config.frequency_hz,
        config.reference_distance_m,
    )


def build_channel(config: ChannelConfig) -> Channel:
    """The channel model a configuration names."""
    return CHANNEL_REGISTRY.get(config.model)(config)
