"""Skeleton editing functions, JSON round trip and export to a joint hierarchy."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.metrics.rig_metrics import topology_metrics
from geometry.skeleton import (
    Linkage,
    NodeKind,
    Skeleton,
    delete_linkage,
    delete_node,
    merge_nodes,
    move_node,
    set_root,
    skeleton_from_dict,
    skeleton_to_dict,
    skeleton_to_rig,
    split_linkage,
)


def _star() -> Skeleton:
    """Joint 0 at the origin, ends 1..3 along +x, +y, -x, each a 11-point chain."""
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]], float)
    kinds = np.array([NodeKind.JOINT, NodeKind.END, NodeKind.END, NodeKind.END])
    links = tuple(Linkage(0, i, np.linspace(nodes[0], nodes[i], 11)) for i in (1, 2, 3))
    vl = np.array([0, 0, 1, 2, -1])
    vp = np.array([0.2, 0.8, 0.5, 1.0, 0.0])
    return Skeleton(nodes, kinds, links, 0, vl, vp, ("made by hand",))


def test_json_round_trip_is_exact_and_bad_files_raise() -> None:
    sk = _star()
    back = skeleton_from_dict(json.loads(json.dumps(skeleton_to_dict(sk))))
    assert np.array_equal(back.nodes, sk.nodes) and np.array_equal(back.kinds, sk.kinds)
    assert back.root == sk.root and back.notes == sk.notes
    assert all(np.array_equal(a.points, b.points) for a, b in zip(back.linkages, sk.linkages))
    assert np.array_equal(back.vertex_linkage, sk.vertex_linkage)
    assert np.allclose(back.vertex_param, sk.vertex_param)
    good = skeleton_to_dict(sk)
    for bad, word in [
        ([], "object"),
        ({**good, "format": "x"}, "format"),
        ({**good, "kinds": ["end"]}, "kinds"),
        ({**good, "kinds": ["end", "end", "end", "elbow"]}, "kind"),
        ({**good, "root": 9}, "root"),
        ({**good, "linkages": [{"start": 0, "end": 7, "points": [[0, 0, 0], [1, 0, 0]]}]}, "node"),
        ({**good, "linkages": [{"start": 0}]}, "linkage 0"),
    ]:
        with pytest.raises(GeometryError, match=word):
            skeleton_from_dict(bad)


def test_rig_export_is_a_tree_rooted_at_the_root_with_chain_joints() -> None:
    sk = set_root(_star(), 1)
    rig = skeleton_to_rig(sk, joint_spacing=0.25)
    assert rig.names[0] == "node1" and rig.parents[0] == -1
    assert topology_metrics(rig)["is_tree"]
    # 4 nodes + 3 interior joints per unit-length linkage at spacing 0.25
    assert rig.n_joints == 4 + 3 * 3
    assert np.allclose(rig.positions[rig.index("node0")], [0, 0, 0])
    only_nodes = skeleton_to_rig(sk, joint_spacing=0)
    assert only_nodes.n_joints == 4


def test_move_node_bends_its_linkages() -> None:
    sk = move_node(_star(), 0, [0.0, -0.2, 0.0])
    assert np.allclose(sk.nodes[0], [0, -0.2, 0])
    for lk in sk.linkages:
        assert np.allclose(lk.points[0], [0, -0.2, 0])  # chains follow the node
        assert np.allclose(lk.points[-1], sk.nodes[lk.end])  # far ends stay


def test_delete_linkage_and_node() -> None:
    sk = delete_linkage(_star(), 1)  # the +y arm
    assert sk.n_nodes == 3 and len(sk.linkages) == 2
    # the joint now has two links: it becomes a connection point
    assert sk.kinds[0] == NodeKind.CONNECTION
    assert sk.vertex_linkage.tolist() == [0, 0, -1, 1, -1]
    # deleting that degree-2 node joins its two linkages into one
    joined = delete_node(sk, 0)
    assert joined.n_nodes == 2 and len(joined.linkages) == 1
    assert joined.linkages[0].length == pytest.approx(2.0)
    assert set(joined.kinds.tolist()) == {NodeKind.END}
    # an end node with its link
    sk2 = delete_node(_star(), 3)
    assert sk2.n_nodes == 3 and topology_metrics(sk2)["end_points"] == 2


def test_merge_and_split() -> None:
    sk = split_linkage(_star(), 0, 0.5)
    assert sk.n_nodes == 5 and len(sk.linkages) == 4
    assert np.allclose(sk.nodes[4], [0.5, 0, 0])
    assert sk.kinds[4] == NodeKind.JOINT
    # vertex 0 (param 0.2) stays on the first half, vertex 1 (0.8) moves to the new linkage
    assert sk.vertex_linkage[0] == 0 and sk.vertex_param[0] == pytest.approx(0.4)
    assert sk.vertex_linkage[1] == 3 and sk.vertex_param[1] == pytest.approx(0.6)
    merged = merge_nodes(sk, 4, 1)  # the new node swallows the +x end
    assert merged.n_nodes == 4 and len(merged.linkages) == 3
    assert np.allclose(merged.nodes[merged.kinds == NodeKind.END].max(axis=0)[0], 0.75)
    with pytest.raises(GeometryError):
        merge_nodes(sk, 2, 2)
    with pytest.raises(GeometryError):
        split_linkage(sk, 0, 1.0)
    with pytest.raises(GeometryError):
        set_root(sk, 42)
