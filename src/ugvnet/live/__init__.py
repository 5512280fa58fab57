"""Real time: the sans-IO routers on real sockets (docs/emulate.md).

``driver`` runs a router on an asyncio UDP socket, ``dataplane`` carries application
packets over a TUN device, ``daemon`` is ``ugvnet node``, and ``emulate`` builds network
namespaces whose links follow a mobility model (``ugvnet emulate``).
"""
