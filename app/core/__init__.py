"""The application core: what ``dualpose`` (:mod:`app.cli`) and the window share, without Qt.

- :mod:`app.core.pipeline`: a document's smoothing settings made into the deformation pipeline
  (:func:`geometry.deform.deform_precompute`).
- :mod:`app.core.render`: the frames of a document drawn off screen (``dualpose render`` and the
  window's clean render).
- :mod:`app.core.rigging`: a rig for a mesh that has none (skeleton, bones, skin binding).
- :mod:`app.core.export`: a document written as glTF (``dualpose export`` and File > Export
  glTF), with its keys' clip and the corrective shapes of its smoothing.
- :mod:`app.core.batch`: a folder of meshes rigged on a Dask cluster (``dualpose batch``,
  :func:`app.core.batch.rig_library`), with a manifest row per mesh.

VTK is allowed here (the off-screen render), Qt is not: an import-linter contract in
``pyproject.toml`` ("The application core has no Qt") keeps it so.
"""
