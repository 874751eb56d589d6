"""Skeleton stage (paper III-A and the start of III-B): the skeleton graph and limb curves."""

from geometry.skeleton.graph import Linkage, NodeKind, Skeleton

__all__ = ["Linkage", "NodeKind", "Skeleton"]
