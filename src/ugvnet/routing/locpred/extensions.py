"""AODV-LocPred's RFC 3561 extensions: the payload codecs and their type numbers.

RFC 3561 §4 / §10 appends extensions to AODV messages in type-length-data form: one octet
type, one octet length (of the data, excluding these two octets), then the data. Types
below 128 may be skipped by nodes that do not understand them, so plain AODV nodes and
Wireshark (which walks the extension list by its length octets and shows unknown types
as raw bytes) still parse the base message. All fields are big-endian (network order).

=====  ====================  ======  ==========================================================
type   name                  length  data
=====  ====================  ======  ==========================================================
100    PATH_METRIC           8       uint32 bottleneck contact time (Hello samples, saturating
                                     at 2^32-1); float32 bottleneck predicted link lifetime
                                     (s; +inf when unknown). On RREQ and RREP.
101    KINEMATIC_STATE       32      float64 time (s) the state refers to (the Hello's build
                                     time; nodes are assumed clock-synchronised, e.g. by
                                     GPS); float32 x, y (m), vx, vy (m/s) of the sender's
                                     estimate extrapolated to that time; float32 sigma_p
                                     (m), sigma_v (m/s), largest 1-D standard deviations
                                     of its position and velocity (see
                                     :func:`let.sigma_summary`). On Hello (RREP with TTL 1)
                                     in protocol ``locpred-let``.
=====  ====================  ======  ==========================================================

The type numbers lie in the skippable range, clear of the RFC's Hello-interval extension (1)
and of the two types Wireshark decodes (2, 3).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ugvnet.routing._frozen import slot_init

#: Extension type of :class:`PathMetric` (RREQ, RREP).
PATH_METRIC_TYPE = 100
#: Extension type of :class:`KinematicState` (Hello).
KINEMATIC_STATE_TYPE = 101

_PATH_METRIC = struct.Struct("!If")
_KINEMATIC = struct.Struct("!d6f")
_FLOAT32 = struct.Struct("!f")
_UINT32_MAX = 2**32 - 1


class ExtensionDecodeError(ValueError):
    """The data of a LocPred extension has the wrong length or invalid values."""


@slot_init
@dataclass(frozen=True, slots=True)
class PathMetric:
    """Bottleneck quality of the path a RREQ or RREP has travelled so far.

    ``contact_samples`` is the smallest contact time (Eq. 8) over the links traversed;
    ``lifetime_s`` the smallest predicted residual link lifetime (inf: not known).
    """

    contact_samples: int
    lifetime_s: float = math.inf

    def encode(self) -> bytes:
        """The extension data (8 bytes)."""
        return _PATH_METRIC.pack(
            min(max(int(self.contact_samples), 0), _UINT32_MAX), float(self.lifetime_s)
        )

    @classmethod
    def decode(cls, data: bytes) -> PathMetric:
        """Parse extension data; :class:`ExtensionDecodeError` on a wrong length or NaN."""
        if len(data) != _PATH_METRIC.size:
            raise ExtensionDecodeError(
                f"PATH_METRIC data must be {_PATH_METRIC.size} bytes, got {len(data)}"
            )
        contact, lifetime = _PATH_METRIC.unpack(data)
        if math.isnan(lifetime) or lifetime < 0.0:
            raise ExtensionDecodeError(f"PATH_METRIC lifetime must be >= 0, got {lifetime}")
        return cls(contact, lifetime)

    def extend(self, contact_samples: int, lifetime_s: float = math.inf) -> PathMetric:
        """The metric after one more link with the given contact time and lifetime.

        The lifetime is rounded to float32, the precision it has on the wire, so that a
        metric a node computes and the same metric coming back in a message compare equal
        (the loop-freedom argument of the route switches relies on it)."""
        # min(a, b) written out as ``b if b < a else a`` (the same value, NaN included,
        # without a call: every RREQ copy a node hears extends a metric)
        own = self.lifetime_s
        life = lifetime_s if lifetime_s < own else own
        if life == math.inf:  # exact in float32 (and the only value with protocol locpred)
            if contact_samples >= self.contact_samples:
                return self  # the link is no bottleneck: the same (frozen) value
            return PathMetric(contact_samples, life)
        fewest = self.contact_samples
        return PathMetric(
            contact_samples if contact_samples < fewest else fewest,
            _FLOAT32.unpack(_FLOAT32.pack(life))[0],
        )


#: The metric of an empty path (nothing traversed yet): neutral for :meth:`PathMetric.extend`.
EMPTY_PATH = PathMetric(_UINT32_MAX, math.inf)


@slot_init
@dataclass(frozen=True, slots=True)
class KinematicState:
    """A node's estimated position (m), velocity (m/s) and uncertainty summary at ``time_s``,
    on Hellos."""

    time_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    sigma_p_m: float
    sigma_v_mps: float

    def encode(self) -> bytes:
        """The extension data (32 bytes)."""
        return _KINEMATIC.pack(
            self.time_s,
            self.x_m,
            self.y_m,
            self.vx_mps,
            self.vy_mps,
            self.sigma_p_m,
            self.sigma_v_mps,
        )

    @classmethod
    def decode(cls, data: bytes) -> KinematicState:
        """Parse extension data; :class:`ExtensionDecodeError` on a wrong length, a non-finite
        value or a negative standard deviation."""
        if len(data) != _KINEMATIC.size:
            raise ExtensionDecodeError(
                f"KINEMATIC_STATE data must be {_KINEMATIC.size} bytes, got {len(data)}"
            )
        vals = _KINEMATIC.unpack(data)
        if not all(math.isfinite(v) for v in vals):
            raise ExtensionDecodeError(f"KINEMATIC_STATE values must be finite, got {vals}")
        if vals[5] < 0.0 or vals[6] < 0.0:
            raise ExtensionDecodeError("KINEMATIC_STATE standard deviations must be >= 0")
        return cls(*vals)


def encode_tlv(ext_type: int, data: bytes) -> bytes:
    """One extension in RFC 3561 type-length-data form (for tests and standalone use)."""
    if not 0 <= ext_type <= 255 or not 1 <= len(data) <= 255:
        raise ValueError("extension type must fit one octet and data be 1..255 bytes")
    return bytes((ext_type, len(data))) + data


def decode_tlvs(blob: bytes) -> list[tuple[int, bytes]]:
    """Split a run of type-length-data extensions; :class:`ExtensionDecodeError` if truncated."""
    out: list[tuple[int, bytes]] = []
    i = 0
    while i < len(blob):
        if i + 2 > len(blob):
            raise ExtensionDecodeError("truncated extension header")
        t, n = blob[i], blob[i + 1]
        if i + 2 + n > len(blob):
            raise ExtensionDecodeError(f"extension type {t} claims {n} bytes, fewer remain")
        out.append((t, bytes(blob[i + 2 : i + 2 + n])))
        i += 2 + n
    return out
