"""Plug-ins by entry point: the one mechanism by which models become available by name.

Every registry (protocols, estimators, mobility models, channels, MACs, node services) is a
:class:`Registry` over one entry-point group. An installed distribution adds a model
without touching ugvnet by declaring, in its ``pyproject.toml``::

    [project.entry-points."ugvnet.protocols"]
    myproto = "mypackage.routing:make_router"

ugvnet's own built-ins are declared the same way in ugvnet's ``pyproject.toml``. Groups are
read lazily through :mod:`importlib.metadata`: listing names imports nothing, an entry
point's object is imported when its name is first looked up. Because every process reads
the installed metadata itself, process-pool and Dask workers see the same plug-ins as the
parent. A name added with :meth:`Registry.register` at run time exists only in the process
that registered it (:meth:`Registry.is_runtime`); campaigns on worker processes refuse such
names with an :class:`~ugvnet.errors.InputError` instead of failing in every worker.

When ugvnet runs from a source checkout (``src/ugvnet`` next to its ``pyproject.toml``) the
built-ins are read from that ``pyproject.toml`` rather than from the installed metadata,
which may describe an older checkout (an editable install made elsewhere).
"""

from __future__ import annotations

import tomllib
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Generic, TypeVar

from pydantic_core import PydanticCustomError

from ugvnet.errors import InputError

#: Entry-point group of each kind of model.
PROTOCOLS = "ugvnet.protocols"
ESTIMATORS = "ugvnet.estimators"
MOBILITY = "ugvnet.mobility"
CHANNELS = "ugvnet.channels"
MAC = "ugvnet.mac"
SERVICES = "ugvnet.services"

T = TypeVar("T")

_DIST_NAME = "ugvnet"


@cache
def _source_tree_entry_points() -> dict[str, dict[str, str]] | None:
    """``{group: {name: "module:attr"}}`` from the ``pyproject.toml`` of the source tree
    this package was imported from, or None when it is not imported from one."""
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    if not pyproject.is_file():
        return None
    project = tomllib.loads(pyproject.read_text("utf-8")).get("project", {})
    if project.get("name") != _DIST_NAME:
        return None
    groups = project.get("entry-points", {})
    return {group: dict(points) for group, points in groups.items()}


def entry_points(group: str) -> list[metadata.EntryPoint]:
    """The entry points of ``group``: ugvnet's built-ins first, then installed plug-ins."""
    source = _source_tree_entry_points()
    installed = list(metadata.entry_points(group=group))
    if source is None:
        return installed
    own = [metadata.EntryPoint(name, value, group) for name, value in source.get(group, {}).items()]
    # The installed ugvnet metadata may describe another checkout: the source tree wins.
    others = [ep for ep in installed if ep.dist is None or ep.dist.name != _DIST_NAME]
    return own + others


def names(group: str) -> str:
    """The entry-point names of ``group``, sorted and comma-separated (for command-line
    help: nothing is imported)."""
    return ", ".join(sorted({ep.name for ep in entry_points(group)}))


class Registry(Generic[T]):
    """Models of one kind by name, from entry-point group ``group`` plus run-time additions.

    ``field`` names the configuration key in the :class:`InputError` an unknown name raises
    (``"protocol"``, ``"mobility"``); ``what`` says what the objects are, for messages.
    """

    def __init__(self, group: str, field: str, what: str = "model") -> None:
        self.group = group
        self.field = field
        self.what = what
        self._points: dict[str, metadata.EntryPoint] | None = None
        self._loaded: dict[str, T] = {}
        self._runtime: dict[str, T] = {}

    def _entry_points(self) -> dict[str, metadata.EntryPoint]:
        if self._points is None:
            points: dict[str, metadata.EntryPoint] = {}
            for ep in entry_points(self.group):
                previous = points.get(ep.name)
                if previous is not None and previous.value != ep.value:
                    raise RuntimeError(
                        f"{self.what} {ep.name!r} is declared twice in entry-point group "
                        f"{self.group!r}: {previous.value} and {ep.value}"
                    )
                points[ep.name] = ep
            self._points = points
        return self._points

    def register(self, name: str, obj: T) -> None:
        """Add ``obj`` as ``name`` in this process only (tests, notebooks, serial runs).

        Worker processes do not see it: declare an entry point for that (module docs).
        """
        if name in self._entry_points():
            raise ValueError(f"{self.what} {name!r} is already provided by an entry point")
        self._runtime[name] = obj

    def unregister(self, name: str) -> None:
        """Remove a name added with :meth:`register` (no-op if absent)."""
        self._runtime.pop(name, None)

    def available(self) -> list[str]:
        """Every name, sorted (imports no plug-in module)."""
        return sorted({*self._entry_points(), *self._runtime})

    def is_runtime(self, name: str) -> bool:
        """True when ``name`` was added by :meth:`register` rather than by an entry point."""
        return name in self._runtime and name not in self._entry_points()

    def get(self, name: str) -> T:
        """The object registered as ``name``; :class:`InputError` listing the names if
        unknown. An entry point is imported on its first lookup; an error inside the
        plug-in's module propagates."""
        if name in self._runtime:
            return self._runtime[name]
        if name not in self._loaded:
            point = self._entry_points().get(name)
            if point is None:
                raise InputError(self.field, name, self._allowed())
            self._loaded[name] = point.load()
        return self._loaded[name]

    def _allowed(self) -> str:
        names = self.available()
        if names:
            return "one of " + ", ".join(names)
        # Nothing at all: the installed metadata lacks even ugvnet's own entry points.
        return (
            f"a {self.what} of entry-point group {self.group!r}, but none is registered "
            "(reinstall ugvnet: pip install -e .)"
        )

    def validate(self, name: str) -> str:
        """For pydantic validators: ``name`` if registered, else an error whose message is
        the list of registered names (the config loader reports it as what is allowed)."""
        if name not in self.available():
            raise PydanticCustomError("unknown_name", "{allowed}", {"allowed": self._allowed()})
        return name
