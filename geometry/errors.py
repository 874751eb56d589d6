"""The one error type of the project.

Every failure a user can cause (a bad file, a mesh that cannot be skeletonized, a cancelled
computation) raises :class:`DualPoseError` or a subclass, with a message that says what is wrong
and, where it helps, what to do.  The GUI shows the message in a dialog and keeps its document; the
command line prints it on stderr and exits with status 2.
"""

from __future__ import annotations


class DualPoseError(Exception):
    """A user-facing error with a message fit to show as it is."""


class MeshReadError(DualPoseError):
    """A file could not be read as a triangle mesh."""


class GeometryError(DualPoseError):
    """A mesh or rig is not fit for the requested stage (e.g. too flat to skeletonize)."""


class CancelledError(DualPoseError):
    """A long computation was cancelled by the user; nothing was changed."""
