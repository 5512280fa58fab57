"""Link layers (MACs), one file per model, chosen by name through
:mod:`ugvnet.netsim.mac_registry` (entry-point group ``ugvnet.mac``)."""
