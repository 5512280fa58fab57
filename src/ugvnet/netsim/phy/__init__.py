"""Physical layers: who receives a frame, interference, carrier sense.

- :mod:`~ugvnet.netsim.phy.threshold`: a frame is received where the channel says so
  (optionally lost where two frames overlap); carrier sense within a fixed range. Used by
  the ``ideal`` and ``csma`` MACs.
- :mod:`~ugvnet.netsim.phy.sinr`: received powers summed over overlapping frames, SINR over
  the whole frame against a per-rate threshold, preamble detection, capture, CCA by energy
  and preamble detection, half duplex. Used by the ``dcf`` MAC.
"""
