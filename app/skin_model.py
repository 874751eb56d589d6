"""The skin model: the document's mesh posed by its rig, with no Qt and no VTK.

:class:`SkinModel` owns what turns a pose into the mesh on screen: the one linear blend skinning
cache of the (mesh, rig) (:func:`geometry.skinning.lbs_precompute`, stacked), and the prepared
deformation pipeline of the chosen method (:class:`app.core.pipeline.Prepared`, which
:class:`app.controllers.deform_controller.DeformController` builds in a worker and hands over with
:meth:`SkinModel.set_prepared`).  It follows the document (mesh, rig, pose, smoothing settings,
the rest-pose view option), poses the mesh and emits :attr:`SkinModel.skin_changed`; the
viewport's mesh (:meth:`widgets.viewport.Viewport.show_skin`), the bones and the coarse wireframe
subscribe to it, as a layer's views subscribe to its model.

Until the chosen method's pipeline is ready for the document as it is (:attr:`SkinModel.ready`),
or for the rest pose, or for plain LBS, the skin is LBS.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from psygnal import Signal

from app.core.pipeline import Prepared, pipeline_key
from app.document.document import Document
from geometry.deform import deform_solve
from geometry.rig import Pose, skinning_matrices
from geometry.skinning import LbsData, lbs_precompute, lbs_solve
from geometry.types import FloatArray

logger = logging.getLogger(__name__)


class SkinModel:
    """The posed mesh of a :class:`app.document.document.Document`.

    After each change, :attr:`points` are the mesh's shown vertices ``(n, 3)`` (None without a
    mesh), :attr:`normals` their normals when the pipeline gave them (None: the view computes
    them), :attr:`coarse_points` the pipeline's coarse mesh (dual resolution only), :attr:`pose`
    the pose shown (the rest pose when the view options ask for it; None without a rig).

    Signals
    -------
    skin_changed()
        The shown skin was computed again.  Views that draw over the mesh without rendering
        connect with the default priority; the one that renders connects with a lower one, so
        that a pose costs one render.
    """

    skin_changed = Signal()

    def __init__(self, document: Document) -> None:
        self.document = document
        self.points: FloatArray | None = None
        self.normals: FloatArray | None = None
        self.coarse_points: FloatArray | None = None
        self.pose: Pose | None = None
        #: the last update used the chosen method's pipeline (not LBS or the rest pose)
        self.deformed = False
        #: milliseconds of the last deform_solve (for the status line and benchmarks)
        self.solve_ms = 0.0
        self._rest_shown = False
        self._prepared: Prepared | None = None
        self._prepared_key: tuple[Any, ...] | None = None
        self._lbs: LbsData | None = None
        self._lbs_key: tuple[Any, Any] | None = None
        for signal in (document.mesh_changed, document.rig_changed, document.pose_changed,
                       document.smoothing_changed):
            signal.connect(self.update)
        document.view_options_changed.connect(self._on_view_options_changed)
        self.update()

    # -- the pipeline ----------------------------------------------------------------------------
    def key(self) -> tuple[Any, ...] | None:
        """What the chosen method's pipeline depends on; None for LBS (or nothing to deform)."""
        s = self.document.state
        return pipeline_key(s.mesh, s.rig, s.smoothing)

    @property
    def prepared(self) -> Prepared | None:
        """The last pipeline handed over (perhaps for an older key: see :attr:`ready`)."""
        return self._prepared

    @property
    def prepared_key(self) -> tuple[Any, ...] | None:
        return self._prepared_key

    @property
    def ready(self) -> bool:
        """The chosen method's pipeline is ready (always True for LBS)."""
        key = self.key()
        return key is None or (self._prepared is not None and self._prepared_key == key)

    def set_prepared(self, key: tuple[Any, ...], prepared: Prepared) -> None:
        """Take the pipeline of ``key``; the skin uses it from now on while the key holds."""
        self._prepared, self._prepared_key = prepared, key
        if self.key() == key:
            self.update()

    # -- skinning --------------------------------------------------------------------------------
    def lbs_data(self) -> LbsData | None:
        """The linear blend skinning of the document's mesh and rig (None: no weights for it)."""
        s = self.document.state
        mesh, rig = s.mesh, s.rig
        key = self._lbs_key
        if key is not None and key[0] is mesh and key[1] is rig:
            return self._lbs
        self._lbs, self._lbs_key = None, (mesh, rig)
        if mesh is not None and rig is not None and rig.weights is not None and \
                rig.weights.shape[0] == mesh.n_vertices:
            # The stacked form: one mat-vec per frame, the fastest measured here (3.5 ms at 100k
            # vertices, 30 ms at 1M, 4 influences) for 3x the memory of the compact one.
            self._lbs = lbs_precompute(mesh.vertices, rig.weights, layout="stacked")
        return self._lbs

    def lbs_points(self, pose: Pose) -> FloatArray | None:
        """The mesh's vertices posed by LBS (the onion skin's ghosts); None without weights."""
        data, rig = self.lbs_data(), self.document.state.rig
        if data is None or rig is None or pose.rotations.shape[0] != rig.n_joints:
            return None
        return lbs_solve(data, skinning_matrices(rig, pose))

    def current_pose(self) -> Pose | None:
        """The document's pose, or the rest pose when it has none for this rig."""
        s = self.document.state
        if s.rig is None:
            return None
        pose = s.pose
        if pose is None or pose.rotations.shape[0] != s.rig.n_joints:
            return Pose.identity(s.rig.n_joints)
        return pose

    def _uses_pipeline(self) -> bool:
        return self._prepared is not None and self.key() is not None and self.ready

    def posed(self, pose: Pose) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """``(points, normals, coarse_points)`` of ``pose``: the chosen method once it is ready,
        else LBS (normals and coarse points None), else the rest vertices."""
        s = self.document.state
        assert s.mesh is not None
        if self._uses_pipeline():
            t = time.perf_counter()
            result = deform_solve(self._prepared.data, pose)
            self.solve_ms = 1e3 * (time.perf_counter() - t)
            return result.vertices, result.normals, result.coarse_vertices
        points = self.lbs_points(pose)
        return (s.mesh.vertices if points is None else points), None, None

    def update(self) -> None:
        """Pose the mesh as the document shows it now and emit :attr:`skin_changed`."""
        s = self.document.state
        self.pose = self.current_pose()
        self.normals = self.coarse_points = None
        self.deformed = False
        self._rest_shown = self.document.view_options.rest_pose
        if s.mesh is None:
            self.points = None
        elif self.pose is None:
            self.points = s.mesh.vertices
        elif self.document.view_options.rest_pose:
            self.pose = Pose.identity(self.pose.rotations.shape[0])
            self.points = s.mesh.vertices
        else:
            self.points, self.normals, self.coarse_points = self.posed(self.pose)
            self.deformed = self._uses_pipeline()
        self.skin_changed.emit()

    def _on_view_options_changed(self) -> None:
        if self.document.view_options.rest_pose != self._rest_shown:
            self.update()
