"""Object specs live in :mod:`mobipush.objects` (no simulator needed); this name is kept for old imports."""

from mobipush.objects import (  # noqa: F401
    CYLINDER,
    EXTRA_BOX,
    PRESETS,
    THESIS_BOX,
    ObjectKind,
    ObjectSpec,
    ObjectSpecError,
    parse_object_spec,
)
