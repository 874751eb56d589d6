"""``dualpose eval-rig PRED GT --mesh MESH [--json]``: score a skeleton against a ground truth.

PRED and GT are RigNet ``.txt`` rigs, our skeleton ``.json`` files or glTF (``.glb``/``.gltf``)
skins.  The report is built from independent blocks (see :data:`BLOCKS`): each takes the loaded
inputs and returns a dict of figures; a new block (e.g. skinning metrics) is one more entry.

The chamfer figures are those of :func:`geometry.metrics.rig_metrics.rig_metrics`: PRED is
scored with every joint and bone it has, so a skeleton scores the same with and without skin
weights; GT drops its helpers (bones whose parent joint carries no weight: a floor root, IK
dummies) when it has weights; bones are sampled as RigNet samples them (``round(L / 0.005)``
intervals per bone, mesh longest side 1).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from geometry.bounded import MAX_TEXT_BYTES, read_bounded
from geometry.errors import DualPoseError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.metrics.rig_metrics import inside_fraction, rig_metrics, topology_metrics
from geometry.rig import Rig
from geometry.skeleton import Skeleton, skeleton_from_dict


@dataclass(frozen=True)
class Inputs:
    """What every metrics block gets."""

    pred: Rig | Skeleton
    gt: Rig | Skeleton
    mesh: TriMesh


def load_rig_like(path: str | Path, *, n_vertices: int | None = None) -> Rig | Skeleton:
    """A rig or skeleton from ``.txt`` (RigNet), ``.json`` (skeleton) or ``.glb``/``.gltf``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise DualPoseError(f"{path}: no such file")
    if suffix == ".txt":
        return read_rignet(path, n_vertices=n_vertices)
    if suffix == ".json":
        try:
            data = json.loads(read_bounded(path, limit=MAX_TEXT_BYTES,
                                           what="skeleton JSON").decode("utf-8"))
        except RecursionError:
            raise DualPoseError(f"{path.name}: cannot read the skeleton JSON (it is nested too "
                                "deeply)") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DualPoseError(f"{path.name}: cannot read the skeleton JSON ({exc})") from None
        return skeleton_from_dict(data)
    if suffix in (".glb", ".gltf"):
        from geometry.io.gltf_skin import read_gltf_rig

        return read_gltf_rig(path)[1]
    raise DualPoseError(
        f"{path.name}: unknown rig type {suffix or '(none)'}; use .txt, .json, .glb"
    )


def skeleton_block(inp: Inputs) -> dict[str, Any]:
    """CD-J2J/J2B/B2B, the prediction's topology and its inside fraction."""
    out: dict[str, Any] = dict(rig_metrics(inp.pred, inp.gt, inp.mesh))
    out.update({f"topology_{k}": v for k, v in topology_metrics(inp.pred).items()})
    out["inside_fraction"] = inside_fraction(inp.pred, inp.mesh)[0]
    return out


def skin_block(inp: Inputs) -> dict[str, Any]:
    """Skin metrics (influence precision/recall, L1, pose distance) when both rigs have weights."""
    from geometry.metrics.skin_metrics import skin_metrics_report

    rigs = (inp.pred, inp.gt)
    if not all(isinstance(r, Rig) and r.weights is not None for r in rigs):
        return {"skipped": "both rigs need skin weights"}
    return dict(skin_metrics_report(inp.pred, inp.gt, inp.mesh))  # type: ignore[arg-type]


#: name -> block; a block returns a flat dict of JSON-ready figures.
BLOCKS: dict[str, Callable[[Inputs], dict[str, Any]]] = {
    "skeleton": skeleton_block,
    "skin": skin_block,
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pred", help="predicted rig: RigNet .txt, skeleton .json or .glb")
    parser.add_argument("gt", help="ground-truth rig: RigNet .txt, skeleton .json or .glb")
    parser.add_argument("--mesh", required=True, help="the mesh both rigs belong to")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    mesh = load_mesh(args.mesh)
    pred = load_rig_like(args.pred, n_vertices=mesh.n_vertices)
    gt = load_rig_like(args.gt, n_vertices=mesh.n_vertices)
    inp = Inputs(pred, gt, mesh)
    # Rigs far from the mesh or from each other may overflow: that is refused below, not warned.
    with np.errstate(all="ignore"):
        report: dict[str, dict[str, Any]] = {name: block(inp) for name, block in BLOCKS.items()}
    bad = [f"{name}.{k}" for name, figures in report.items() for k, v in figures.items()
           if isinstance(v, float) and not math.isfinite(v)]
    if bad:
        raise DualPoseError(f"the rigs cannot be compared: {', '.join(bad[:3])} "
                            f"{'is' if len(bad) == 1 else 'are'} not finite (are the rigs and "
                            "the mesh in the same units and place?)")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, figures in report.items():
            body = ", ".join(
                f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}" for k, v in figures.items()
            )
            print(f"{name}: {body}")
    return 0
