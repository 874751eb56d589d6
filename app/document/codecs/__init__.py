"""One codec per stored :class:`~app.document.document.DocumentState` field (``base.Codec``).

``app/document/project_io.py`` writes and reads the container (zip, manifest, bounded member
reads, versions) and runs these in :data:`CODECS` order, which is also the manifest's order;
a codec may use the fields decoded before it (the skeleton, rig and smoothing check their
per-vertex arrays against the mesh, the poses and curves their joints against the rig).  A
field of the state without a codec here is not saved, and loads with its default.
"""

from app.document.codecs.actions import ACTIONS, TIMING
from app.document.codecs.base import Codec, ProjectError
from app.document.codecs.mesh import MESH, REPAIRS, REPORT, SOURCE_PATH
from app.document.codecs.orientation import ORIENTATION
from app.document.codecs.pose import KEYS, POSE
from app.document.codecs.posing import PINS, POSE_LIBRARY
from app.document.codecs.rig import RIG
from app.document.codecs.skeleton import SKELETON
from app.document.codecs.smoothing import SMOOTHING
from app.document.codecs.timeline import TIMELINE
from app.document.codecs.view import VIEW

CODECS: tuple[Codec, ...] = (SOURCE_PATH, MESH, REPORT, REPAIRS, SKELETON, RIG, POSE, KEYS,
                             TIMELINE, SMOOTHING, VIEW, ORIENTATION, TIMING, ACTIONS,
                             PINS, POSE_LIBRARY)

__all__ = ["CODECS", "Codec", "ProjectError"]
