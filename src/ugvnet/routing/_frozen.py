"""A faster ``__init__`` for the frozen slotted dataclasses built on every reception.

A frozen dataclass's generated ``__init__`` stores each field with
``object.__setattr__(self, name, value)``: a global lookup, an attribute lookup and a
generic call per field. Routers build several such objects per received frame (the decoded
message, the events and actions), so this costs: a 12-field :class:`~.aodv.messages.Rreq`
takes about 2.0 us to build, the same object filled through its slot descriptors about
0.8 us (``timeit``, Python 3.11). :func:`slot_init` gives a class that faster ``__init__``;
everything else the dataclass generated (``__eq__``, ``__hash__``, ``__repr__``,
``__setattr__`` raising ``FrozenInstanceError``, ``__match_args__``, pickling) is kept, and
the new ``__init__`` has the same parameters and defaults, so callers cannot tell.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

T = TypeVar("T")


def slot_init(cls: type[T]) -> type[T]:
    """Replace the ``__init__`` of frozen slotted dataclass ``cls`` by one that fills each
    slot through its descriptor (then calls ``__post_init__``, if the class has one).

    Apply it above ``@dataclass(frozen=True, slots=True)``. Fields with a
    ``default_factory`` or ``init=False`` are not supported (none of ours have them).
    """
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen or "__slots__" not in cls.__dict__:
        raise TypeError(f"{cls.__name__}: slot_init needs a frozen dataclass with slots")
    namespace: dict[str, Any] = {}
    args, body = [], []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not f.init or f.default_factory is not dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{f.name}: slot_init supports plain defaults only")
        namespace[f"_set_{f.name}"] = cls.__dict__[f.name].__set__
        if f.default is dataclasses.MISSING:
            args.append(f.name)
        else:
            namespace[f"_default_{f.name}"] = f.default
            args.append(f"{f.name}=_default_{f.name}")
        body.append(f"    _set_{f.name}(self, {f.name})")
    if hasattr(cls, "__post_init__"):
        body.append("    self.__post_init__()")
    source = f"def __init__(self, {', '.join(args)}):\n" + "\n".join(body or ["    pass"])
    exec(source, namespace)  # as dataclasses builds the __init__ it replaces
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init  # type: ignore[method-assign]
    return cls
