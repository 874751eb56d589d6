"""Skeleton stage (paper III-A and the start of III-B): the skeleton graph and limb curves.

* :func:`extract_skeleton`, :class:`SkeletonOptions` — automatic extraction from a mesh
  (:mod:`.extract`, over :mod:`.body`, :mod:`.levelsets` and :mod:`.chains`);
* :class:`LimbCurve`, :func:`fit_limb_curve`, :func:`limb_curves` — NURBS limb curves;
* :func:`skeleton_to_dict`, :func:`skeleton_from_dict`, :func:`skeleton_to_rig` — I/O;
* :func:`move_node`, :func:`delete_node`, :func:`delete_linkage`, :func:`merge_nodes`,
  :func:`split_linkage`, :func:`set_root` — editing, each returning a new :class:`Skeleton`.
"""

from geometry.skeleton.curves import LimbCurve, fit_limb_curve, limb_curves
from geometry.skeleton.edit import (
    delete_linkage,
    delete_node,
    merge_nodes,
    move_node,
    set_root,
    split_linkage,
)
from geometry.skeleton.extract import SkeletonOptions, extract_skeleton
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton
from geometry.skeleton.io import skeleton_from_dict, skeleton_to_dict, skeleton_to_rig

__all__ = [
    "LimbCurve",
    "Linkage",
    "NodeKind",
    "Skeleton",
    "SkeletonOptions",
    "delete_linkage",
    "delete_node",
    "extract_skeleton",
    "fit_limb_curve",
    "limb_curves",
    "merge_nodes",
    "move_node",
    "set_root",
    "skeleton_from_dict",
    "skeleton_to_dict",
    "skeleton_to_rig",
    "split_linkage",
]
