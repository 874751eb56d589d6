"""The scene's state, with no Qt and no VTK: see :class:`Document`."""

from app.document.document import (
    Document,
    DocumentState,
    KeyPose,
    Selection,
    SmoothingSettings,
    Timeline,
    ViewOptions,
)

__all__ = ["Document", "DocumentState", "KeyPose", "Selection", "SmoothingSettings", "Timeline",
           "ViewOptions"]
