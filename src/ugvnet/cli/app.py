"""Entry point of the ``ugvnet`` command.

Each sub-command lives in its own module of this package and exposes
``register(app: typer.Typer) -> None``; adding a command is adding a module name to
:data:`COMMAND_MODULES`. User mistakes (:class:`ugvnet.errors.InputError`, click usage
errors) become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from typing import Any

import typer

from ugvnet import __version__
from ugvnet.errors import DeprecatedKeyWarning, InputError, printable

# Typer vendors its own copy of click; take the exception classes from the public ones.
_UsageError: Any = typer.BadParameter.__mro__[1]
_ClickException: Any = typer.BadParameter.__mro__[2]

COMMAND_MODULES = (
    "ugvnet.cli.track",
    "ugvnet.cli.simulate",
    "ugvnet.cli.campaign",
    "ugvnet.cli.reproduce",
    "ugvnet.cli.view",
    "ugvnet.cli.emulate",
    "ugvnet.cli.node",
)

app = typer.Typer(
    name="ugvnet",
    help="Reliable routing for tactical UGV ad hoc networks (AODV, AODV-LocPred, EKF tracking).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"ugvnet {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version."
    ),
) -> None:
    """ugvnet command line."""


for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def fail(message: str, status: int = 2) -> None:
    """Print one line on stderr (control characters escaped) and exit."""
    sys.stderr.write(f"ugvnet: error: {printable(message)}\n")
    raise SystemExit(status)


#: click's phrases for a value of the wrong type, in plain words.
_TYPE_WORDS = (
    ("valid integer", "a whole number"),
    ("valid number", "a number"),
    ("valid float", "a number"),
    ("valid boolean", "true or false"),
)


def _bad_parameter(exc: Exception, argv: list[str]) -> str | None:
    """``--nodes: got '3.5'; allowed: a whole number`` for a value click could not convert."""
    param = getattr(exc, "param", None)
    opts = getattr(param, "opts", None)
    if not opts:
        return None
    option = max(opts, key=len)
    message = str(getattr(exc, "format_message", exc.__str__)())
    words = next((w for key, w in _TYPE_WORDS if key in message), None)
    if words is None:
        return None
    value = None
    for i, arg in enumerate(argv):
        name, eq, rest = arg.partition("=")
        if arg in opts and i + 1 < len(argv):
            value = argv[i + 1]
        elif eq and name in opts:
            value = rest
    return str(InputError(option, value, words))


def _one_line_warnings(default: Any) -> Any:
    """A ``warnings.showwarning`` that prints a :class:`DeprecatedKeyWarning` as one line
    (``ugvnet: warning: ...``) and leaves every other warning to ``default``."""

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, DeprecatedKeyWarning):
            sys.stderr.write(f"ugvnet: warning: {printable(str(message))}\n")
        else:
            default(message, category, *args, **kwargs)

    return show


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; map user errors to a one-line message and exit status 2."""
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings(warnings.showwarning)
            result = app(args=argv, prog_name="ugvnet", standalone_mode=False)
    except InputError as exc:
        fail(str(exc))
    except _UsageError as exc:
        plain = _bad_parameter(exc, list(sys.argv[1:] if argv is None else argv))
        if plain is not None:
            fail(plain)
        ctx = getattr(exc, "ctx", None)
        hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        fail(f"{exc.format_message()}{hint}")
    except _ClickException as exc:
        fail(exc.format_message(), exc.exit_code or 2)
    except typer.Abort:
        fail("aborted", 130)
    except typer.Exit as exc:
        raise SystemExit(exc.exit_code) from None
    except KeyboardInterrupt:
        fail("interrupted", 130)
    if isinstance(result, int) and result:
        raise SystemExit(result)


if __name__ == "__main__":  # pragma: no cover
    main()
