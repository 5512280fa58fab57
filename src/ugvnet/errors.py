"""User-facing errors.

Every mistake a user can make (a bad CLI option, a bad configuration value, an unreadable
file) is raised as :class:`InputError`. The CLI turns it into one line on stderr and exit
status 2; library users get an exception that names the field, the value and what is allowed.
"""

from __future__ import annotations

import re
from typing import Any

#: Longest rendering of a user's value in a message (a pasted file must not flood stderr).
MAX_VALUE_CHARS = 120

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """``text`` with control characters (newlines, escape sequences, NUL) written as
    ``\\xNN``, so a message from user input stays one harmless line on a terminal."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


def show_value(value: Any) -> str:
    """A user's value for a message: its repr (which escapes control characters in
    strings), shortened to :data:`MAX_VALUE_CHARS`."""
    text = format(value, ".6g") if isinstance(value, float) else printable(repr(value))
    if len(text) > MAX_VALUE_CHARS:
        text = text[: MAX_VALUE_CHARS - 3] + "..."
    return text


class InputError(ValueError):
    """A user-supplied value is not allowed.

    Parameters
    ----------
    field:
        Dotted name of the offending option or configuration key (``"runs"``,
        ``"network.range_m"``).
    value:
        The value that was given.
    allowed:
        Human-readable description of what is allowed (``"an integer >= 1"``).
    """

    def __init__(self, field: str, value: Any, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(
            f"{printable(str(field))}: got {show_value(value)}; allowed: {printable(str(allowed))}"
        )


def require(condition: bool, field: str, value: Any, allowed: str) -> None:
    """Raise :class:`InputError` unless ``condition`` holds."""
    if not condition:
        raise InputError(field, value, allowed)


class DeprecatedKeyWarning(FutureWarning):
    """A configuration file uses an old key name; the message names the new key. Shown to
    users (a :class:`FutureWarning`), once per message; the CLI prints it as one line."""
