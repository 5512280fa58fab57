"""Reading an emulator capture with tshark (fields of every AODV message)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

TSHARK = shutil.which("tshark")
_NAMES = ("t", "eth_src", "eth_dst", "src", "dst", "ttl", "type")


def aodv_rows(path: Path) -> list[dict[str, str]]:
    """One dict per AODV message: time, eth src/dst, ip src/dst, ttl, type."""
    fields = ["frame.time_epoch", "eth.src", "eth.dst", "ip.src", "ip.dst", "ip.ttl", "aodv.type"]
    cmd = [TSHARK, "-r", str(path), "-Y", "aodv", "-T", "fields"]
    for f in fields:
        cmd += ["-e", f]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        values = line.split("\t")
        rows.append(
            dict(
                zip(["t", "eth_src", "eth_dst", "src", "dst", "ttl", "type"], values, strict=False)
            )
        )
    return rows


def malformed_count(path: Path) -> int:
    """Frames tshark reports as malformed."""
    out = subprocess.run(
        [TSHARK, "-r", str(path), "-Y", "_ws.malformed || _ws.expert.severity >= error"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return len(out.splitlines())


def frame_count(path: Path) -> int:
    out = subprocess.run([TSHARK, "-r", str(path)], capture_output=True, text=True, check=True)
    return len(out.stdout.splitlines())
