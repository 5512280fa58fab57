"""Which code produced a result: the ugvnet version and a fingerprint of its source.

The fingerprint is the SHA-256 over every ``.py`` file of the installed ``ugvnet`` package
(relative path and bytes, in sorted path order), computed once per process. Any edit of the
package's code changes it, so a stored result made by other code is recognised as stale
(docs/experiments.md, "Results record their code"). Data files (presets) are configuration
and are hashed into the run key by the configuration instead.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import ugvnet
from ugvnet import __version__


@dataclass(frozen=True)
class CodeIdentity:
    """The version and the source fingerprint (hex SHA-256) of the code."""

    version: str
    fingerprint: str

    def label(self) -> str:
        """Short form for tables: ``0.1.0 (3f2a9c1b04de)``."""
        return f"{self.version} ({self.fingerprint[:12]})"


def source_fingerprint(package_dir: str | Path) -> str:
    """SHA-256 over the ``.py`` files below ``package_dir`` (path + contents)."""
    root = Path(package_dir)
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode("utf-8") + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


@lru_cache(maxsize=1)
def current_code() -> CodeIdentity:
    """The identity of the running ugvnet (hashed once per process)."""
    return CodeIdentity(__version__, source_fingerprint(Path(ugvnet.__file__).parent))
