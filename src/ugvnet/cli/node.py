"""`ugvnet node`: one router as a foreground daemon on a real interface (docs/emulate.md).

Thin: check privileges, read the optional TOML, run :func:`ugvnet.live.daemon.run_node`.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add ``node`` to the application."""

    @app.command("node")
    def node_command(
        iface: str = typer.Option(..., "--iface", "-i", help="Radio interface (10.0.x.y address)."),
        protocol: str = typer.Option(None, "--protocol", "-p", help="aodv, locpred, locpred-let."),
        config: Path = typer.Option(None, "--config", help="TOML: [protocol], jitter_max_s, seed."),
        seed: int = typer.Option(None, "--seed", help="Seed of the broadcast jitter (1)."),
        stats_out: Path = typer.Option(
            None, "--stats-out", help="Write the daemon's counters as JSON here on exit."
        ),
    ) -> None:
        """Run one router on IFACE until SIGINT/SIGTERM, logging route changes."""
        from ugvnet.config_io import build_model, read_toml
        from ugvnet.live.daemon import NodeConfig, run_node
        from ugvnet.live.dataplane import missing_privileges
        from ugvnet.live.driver import RouterFailure

        missing = missing_privileges()
        if missing is not None:
            sys.stderr.write(f"ugvnet: error: node needs {missing}\n")
            raise SystemExit(2)
        data = read_toml(config) if config is not None else {}
        if protocol is not None:
            data.setdefault("protocol", {})["name"] = protocol
        if seed is not None:
            data["seed"] = seed
        cfg = build_model(NodeConfig, data)
        logging.basicConfig(
            level=logging.INFO, format="%(asctime)s %(message)s", stream=sys.stderr, force=True
        )
        try:
            run_node(iface, cfg, stats_out)
        except RouterFailure as exc:  # the daemon has removed what it created
            sys.stderr.write(f"ugvnet: error: {exc}\n")
            raise SystemExit(1) from None
