"""Checks shared by the commands: option names in messages, output paths before any work.

A configuration error names the configuration key (``duration_s``); when the value came
from a command-line option, the user should read the option they typed (``--duration``).
:func:`option_names` re-labels such errors. :func:`check_output_file` and
:func:`check_output_dir` refuse an output path that cannot be written *before* a run starts,
so a mistake costs a second, not the whole run.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from ugvnet.errors import InputError


@contextmanager
def option_names(fields_to_options: Mapping[str, str]) -> Iterator[None]:
    """Re-raise an :class:`InputError` about one of ``fields_to_options``'s keys (a dotted
    configuration field, or a prefix of one) under the option's name (``"--duration"``).

    Only the options the user actually gave belong in the mapping: a value that came from a
    TOML file is reported under its key."""
    try:
        yield
    except InputError as exc:
        option = _option_for(exc.field, fields_to_options)
        if option is None:
            raise
        raise InputError(option, exc.value, exc.allowed) from None


def _option_for(field: str, mapping: Mapping[str, str]) -> str | None:
    for key, option in mapping.items():
        if field == key or field.startswith(key + "."):
            return option
    return None


def _nearest_existing(path: Path) -> Path:
    probe = path.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def check_output_file(path: Path, option: str) -> Path:
    """Refuse ``path`` as a file to write unless it can be written: not a folder, its
    folder exists or can be created, and is writable. Returns ``path``."""
    if path.is_dir():
        raise InputError(option, str(path), "a file path (this is an existing folder)")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(option, str(path), "a writable file (permission denied)")
    _check_creatable_dir(path.parent, option, str(path))
    return path


def check_outputs_apart(
    folders: Mapping[str, Path | None], files: Mapping[str, Path | None]
) -> None:
    """Refuse two file outputs at one path, and a file output at or above a folder output
    (option -> path; None for an option not given). Each path alone passes its check while
    none exists yet; the second write would overwrite the first, or find a folder where it
    writes a file."""
    folder_paths = {o: Path(os.path.abspath(p)) for o, p in folders.items() if p is not None}
    seen: dict[Path, str] = {}
    for option, given in files.items():
        if given is None:
            continue
        path = Path(os.path.abspath(given))
        if path in seen:
            raise InputError(option, str(given), f"a path other than {seen[path]}'s")
        seen[path] = option
        for folder_option, folder in folder_paths.items():
            if path == folder or path in folder.parents:
                raise InputError(
                    option, str(given), f"a file path outside the {folder_option} folder's path"
                )


def check_output_dir(path: Path, option: str) -> Path:
    """Refuse ``path`` as an output folder unless it is (or can be created as) a writable
    folder. Returns ``path``."""
    _check_creatable_dir(path, option, str(path))
    return path


def _check_creatable_dir(folder: Path, option: str, shown: str) -> None:
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise InputError(option, shown, f"a path whose folder is not a file ({base} is a file)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(option, shown, f"a path in a writable folder ({base} is not writable)")
    if str(folder.absolute()).startswith(("/proc/", "/sys/")) or folder.absolute() in (
        Path("/proc"),
        Path("/sys"),
    ):
        raise InputError(option, shown, "a path outside /proc and /sys")
