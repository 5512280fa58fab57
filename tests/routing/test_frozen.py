"""slot_init: the faster __init__ must be indistinguishable from the dataclass-generated one."""

from __future__ import annotations

import dataclasses
import inspect
import pickle

import pytest

from ugvnet.routing import base
from ugvnet.routing._frozen import slot_init
from ugvnet.routing.aodv import messages
from ugvnet.routing.locpred import extensions

# every class the routers build per reception carries the faster __init__
CLASSES = [
    obj
    for module in (base, messages, extensions)
    for obj in vars(module).values()
    if isinstance(obj, type)
    and dataclasses.is_dataclass(obj)
    and obj.__module__ == module.__name__
    and obj.__dataclass_params__.frozen  # type: ignore[attr-defined]
]


def _reference(cls: type) -> type:
    """The same fields as ``cls`` in a plain frozen slotted dataclass (generated __init__)."""
    fields = [
        (f.name, f.type, dataclasses.field(default=f.default))
        if f.default is not dataclasses.MISSING
        else (f.name, f.type)
        for f in dataclasses.fields(cls)
    ]
    return dataclasses.make_dataclass(cls.__name__, fields, frozen=True, slots=True)


def test_every_frozen_routing_dataclass_uses_slot_init() -> None:
    assert len(CLASSES) >= 15
    for cls in CLASSES:
        assert cls.__init__.__qualname__ == f"{cls.__qualname__}.__init__"
        assert "_set_" in cls.__init__.__code__.co_names[0], cls  # the descriptor setters


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_same_signature_as_the_generated_init(cls: type) -> None:
    ours = inspect.signature(cls.__init__)
    ref = inspect.signature(_reference(cls).__init__)
    assert list(ours.parameters) == list(ref.parameters)
    for name, p in ours.parameters.items():
        assert p.default == ref.parameters[name].default, name
        assert p.kind == ref.parameters[name].kind, name


def test_fields_defaults_equality_hash_and_immutability() -> None:
    ext = (messages.Extension(100, b"\x00\x00\x00\x05\x7f\x80\x00\x00"),)
    r = messages.Rreq(3, 5, 0, 7, 9, hop_count=2, unknown_seq=True, extensions=ext)
    assert (r.rreq_id, r.dest, r.dest_seq, r.orig, r.orig_seq, r.hop_count) == (3, 5, 0, 7, 9, 2)
    assert (r.join, r.repair, r.gratuitous, r.destination_only, r.unknown_seq) == (
        False,
        False,
        False,
        False,
        True,
    )
    assert r.extensions is ext
    same = messages.Rreq(
        rreq_id=3, dest=5, dest_seq=0, orig=7, orig_seq=9, hop_count=2, unknown_seq=True
    )
    assert same != r and dataclasses.replace(same, extensions=ext) == r
    assert hash(dataclasses.replace(same, extensions=ext)) == hash(r)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.hop_count = 3  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(r)) == r
    assert messages.decode(messages.encode(r)) == r
    assert repr(base.SetTimer(("hello",), 1.5)) == "SetTimer(key=('hello',), at_s=1.5)"


def test_missing_argument_and_post_init_validation_still_raise() -> None:
    with pytest.raises(TypeError):
        messages.Rrep(1, 2, 3)  # type: ignore[call-arg]  (lifetime_ms missing)
    with pytest.raises(ValueError, match="outside 1..255"):
        messages.Extension(0, b"")  # __post_init__ still runs
    with pytest.raises(ValueError, match="1..255 destinations"):
        messages.Rerr(())


def test_rejects_classes_it_cannot_speed_up() -> None:
    @dataclasses.dataclass(slots=True)
    class Mutable:
        a: int

    @dataclasses.dataclass(frozen=True, slots=True)
    class Factory:
        a: list = dataclasses.field(default_factory=list)

    with pytest.raises(TypeError, match="frozen dataclass with slots"):
        slot_init(Mutable)
    with pytest.raises(TypeError, match="plain defaults"):
        slot_init(Factory)
