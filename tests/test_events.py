"""Input events: each class's ``type`` is the name a recording gives it."""

from __future__ import annotations

from armcli.events import EVENT_TYPES


def test_every_event_type_names_its_class():
    for name, cls in EVENT_TYPES.items():
        event = cls._make([0.0] * len(cls._fields))
        assert event.type == name and event.t == 0.0
    assert len(set(EVENT_TYPES.values())) == len(EVENT_TYPES)
