"""File formats: meshes (OBJ, PLY, STL, OFF, glTF), rigged glTF in and out, BVH motion, RigNet rigs.

Every reader is bounded (:mod:`geometry.bounded`) and raises its own
:class:`geometry.errors.DualPoseError` subclass; every writer goes through :mod:`geometry.atomic`.
"""
