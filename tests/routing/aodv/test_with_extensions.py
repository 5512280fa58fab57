"""``_with_extensions`` builds messages field by field (for speed): it must give exactly
what ``dataclasses.replace`` gives, for every field, so that a field added to a message
later cannot be dropped silently."""

from dataclasses import fields, replace

from ugvnet.routing.aodv.messages import Extension, Rrep, Rreq
from ugvnet.routing.aodv.router import _with_extensions


def _non_default(cls):
    # every field set to a value different from its default, so a dropped one shows
    values = {}
    for i, f in enumerate(fields(cls)):
        if f.type in ("bool",):
            values[f.name] = True
        elif f.name == "extensions":
            values[f.name] = (Extension(5, b"old"),)
        else:
            values[f.name] = 7 + i
    return cls(**values)


def test_rreq_and_rrep_match_dataclasses_replace() -> None:
    new = (Extension(6, b"new"),)
    for cls in (Rreq, Rrep):
        msg = _non_default(cls)
        out = _with_extensions(msg, new)
        assert out == replace(msg, extensions=new)
        assert type(out) is cls


def test_unchanged_extensions_return_the_same_object() -> None:
    msg = _non_default(Rreq)
    assert _with_extensions(msg, (Extension(5, b"old"),)) is msg
