"""Benchmark of skeleton extraction on every shared mesh: time per step, topology, centredness,
and the RigNet chamfer metrics against the shared ground-truth rigs.

Run: ``python -m tests.bench.bench_skeleton [--render DIR] [--limb-floor F] [NAME ...]``
(needs ../shared/data);
``--render`` draws each skeleton (red, end points as balls) inside its translucent mesh, with the
ground-truth bones (green) where there is a rig, from the front and the side into
``DIR/NAME.png`` (pyvista off-screen: run it under Xvfb or with EGL).  Timings are
of a 2-core machine shared with other work: read them as rough, and compare the ``x dijkstra``
column (time over one scipy Dijkstra sweep of the same mesh, measured in the same run) to see
our cost independent of the machine's load.
"""

from __future__ import annotations

import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.metrics.rig_metrics import inside_fraction, rig_metrics, topology_metrics
from geometry.skeleton import NodeKind, extract_skeleton, skeleton_to_rig
from geometry.skeleton.extract import STEPS

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
#: CGAL 5.5 mean-curvature skeleton on the six shared rigs (measured once), longest side = 1.
CGAL_MEAN = {"cd_b2b": 0.039, "cd_j2b": 0.039}
FLOOR_B2B, AIM_B2B = 0.035, 0.022
#: end points we expect per mesh (limbs that read as such), for the table's check column.
EXPECTED_ENDS = {
    "human_man_smpl": (5, 5),
    "m2m_human_male": (5, 5),
    "spot": (5, 9),
    "cat": (5, 8),
    "armadillo_29k": (5, 8),
    "hand_closed": (6, 6),
    "dino_cgal": (5, 9),
    "camel_cgal": (6, 7),
    "elephant_cgal": (6, 9),
    "teddy_bear_cgal": (5, 7),
    "diplodocus_cgal": (6, 6),
    "scorpion_100k": (11, 14),
    "m2m_fox": (6, 8),
    "m2m_trex": (5, 8),
}
#: the limbs that read as end points on the renders (``--render``) of the six rigged meshes and
#: a few others;
#: these meshes' expected count is their sum (it replaces the range above).
EXPECTED_PARTS: dict[str, dict[str, int]] = {
    "m2m_human_male": {"arms": 2, "legs": 2, "head": 1},
    "m2m_fox": {"legs": 4, "tail": 1, "head": 1, "ears": 2},
    "m2m_bird": {"wings": 2, "legs": 2, "head": 1, "tail": 1},
    "m2m_trex": {"legs": 2, "arms": 2, "tail": 1, "head": 1, "jaw": 1},
    "m2m_shark": {"head": 1, "jaw": 1, "tail lobes": 2, "dorsal fin": 1, "pectoral fins": 2,
                  "pelvic fins": 2},
    "panda3d_panda": {"legs": 4, "head": 1, "ears": 2},
    "camel_cgal": {"legs": 4, "tail": 1, "head": 1, "ears": 2},
    "armadillo_29k": {"legs": 2, "arms": 2, "tail": 1, "head": 1, "ears": 2},
    "scorpion_100k": {"legs": 8, "pincer fingers": 4, "tail": 1},
}
for _name, _parts in EXPECTED_PARTS.items():
    EXPECTED_ENDS[_name] = (sum(_parts.values()),) * 2


def _dijkstra_time(mesh) -> float:
    f = mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    w = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    g = sp.csr_array((w, (e[:, 0], e[:, 1])), shape=(mesh.n_vertices,) * 2)
    t = time.perf_counter()
    csgraph.dijkstra(g, directed=False, indices=0)
    return time.perf_counter() - t


def bench_one(path: Path, limb_floor: float = 0.0) -> dict:
    mesh = load_mesh(path)
    marks: list[tuple[float, str]] = []

    def progress(_frac: float, msg: str) -> None:
        marks.append((time.perf_counter(), msg.split(":")[0]))

    t0 = time.perf_counter()
    skel = extract_skeleton(mesh, progress=progress, limb_floor=limb_floor)
    total = time.perf_counter() - t0
    marks.append((t0 + total, "end"))
    steps: dict[str, float] = dict.fromkeys(STEPS, 0.0)
    for (ta, name), (tb, _) in pairwise(marks):
        steps[name] = steps.get(name, 0.0) + tb - ta
    row = {
        "name": path.stem,
        "faces": mesh.n_faces,
        "time": total,
        "steps": steps,
        "x_dijkstra": total / max(_dijkstra_time(mesh), 1e-6),
        "ends": int(np.sum(skel.kinds == NodeKind.END)),
        "joints": int(np.sum(skel.kinds == NodeKind.JOINT)),
        "conn": int(np.sum(skel.kinds == NodeKind.CONNECTION)),
        "tree": topology_metrics(skel)["is_tree"],
        "inside": inside_fraction(skel, mesh)[0],
        "skeleton": skel,
    }
    rig_path = DATA / "rigs" / f"{path.stem}_rig.txt"
    if rig_path.is_file():
        gt = read_rignet(rig_path, n_vertices=mesh.n_vertices)
        row.update(rig_metrics(skeleton_to_rig(skel), gt, mesh))
    return row


def render(path: Path, skel, out_dir: Path) -> Path:
    """Two views (front, side) of the skeleton inside the mesh, GT bones beside it."""
    import pyvista as pv

    from geometry.metrics.rig_metrics import bones_of

    mesh = load_mesh(path)
    faces = np.hstack([np.full((mesh.n_faces, 1), 3), mesh.faces]).ravel()
    surf = pv.PolyData(mesh.vertices, faces)
    diag = mesh.bbox_diagonal
    rig_path = DATA / "rigs" / f"{path.stem}_rig.txt"
    gt = None
    if rig_path.is_file():
        gt = bones_of(read_rignet(rig_path, n_vertices=mesh.n_vertices), skip_helpers=True)
    pl = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(1400, 700))
    for col, view in enumerate(("xy", "zy" if np.ptp(mesh.vertices[:, 2]) > 0 else "xz")):
        pl.subplot(0, col)
        pl.add_mesh(surf, color="lightgray", opacity=0.25)
        for lk in skel.linkages:
            pl.add_mesh(pv.Spline(lk.points, max(len(lk.points), 2)).tube(radius=0.004 * diag),
                        color="red")
        ends = skel.nodes[skel.kinds == NodeKind.END]
        joints = skel.nodes[skel.kinds != NodeKind.END]
        pl.add_mesh(pv.PolyData(ends), color="blue", point_size=14,
                    render_points_as_spheres=True)
        pl.add_mesh(pv.PolyData(joints), color="orange", point_size=9,
                    render_points_as_spheres=True)
        if gt is not None and gt.segments.size:
            lines = np.hstack([np.full((gt.segments.shape[0], 1), 2),
                               np.arange(2 * gt.segments.shape[0]).reshape(-1, 2)]).ravel()
            pl.add_mesh(pv.PolyData(gt.segments.reshape(-1, 3), lines=lines), color="green",
                        line_width=3)
        getattr(pl, f"view_{view}")()
        pl.add_text(f"{path.stem} ({view})", font_size=10)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{path.stem}.png"
    pl.screenshot(str(out))
    pl.close()
    return out


def main(argv: list[str]) -> int:
    render_dir = None
    limb_floor = 0.0  # --limb-floor F: SkeletonOptions.limb_floor (short limbs per branch)
    if "--limb-floor" in argv:
        i = argv.index("--limb-floor")
        limb_floor = float(argv[i + 1])
        argv = argv[:i] + argv[i + 2 :]
    if "--render" in argv:
        i = argv.index("--render")
        render_dir = Path(argv[i + 1])
        argv = argv[:i] + argv[i + 2 :]
    if not (DATA / "meshes").is_dir():
        print(f"skipped: {DATA} is absent (the shared test data sits beside the checkout)")
        return 0
    paths = sorted((DATA / "meshes").glob("*.obj"))
    if argv:
        paths = [p for p in paths if p.stem in argv]
    short = {
        "repair": "rep",
        "refine": "ref",
        "geodesics": "geo",
        "reeb graph": "reeb",
        "end points": "ends",
        "links": "link",
        "connection points": "conn",
        "correspondence": "corr",
    }
    head = (
        f"{'mesh':18s} {'faces':>6s} {'time s':>6s} {'x dijk':>6s} "
        + " ".join(f"{short[s]:>5s}" for s in STEPS)
        + f" {'ends':>4s} {'exp':>5s} {'jnt':>3s} {'con':>3s} {'tree':>4s} {'inside':>6s}"
        + f" {'J2J':>6s} {'J2B':>6s} {'B2B':>6s} {'target':>7s}"
    )
    print(head)
    rows = []
    for p in paths:
        r = bench_one(p, limb_floor)
        rows.append(r)
        if render_dir is not None:
            render(p, r["skeleton"], render_dir)
        exp = EXPECTED_ENDS.get(r["name"])
        exp_s = f"{exp[0]}-{exp[1]}" if exp else "-"
        limit = 8.0 if r["faces"] > 75_000 else 5.0 if r["faces"] > 30_000 else None
        target = "-" if limit is None else ("ok" if r["time"] <= limit else f">{limit:g}s")
        metrics = (
            f" {r['cd_j2j']:6.4f} {r['cd_j2b']:6.4f} {r['cd_b2b']:6.4f}"
            if "cd_b2b" in r
            else f" {'':6s} {'':6s} {'':6s}"
        )
        print(
            f"{r['name']:18s} {r['faces']:6d} {r['time']:6.2f} {r['x_dijkstra']:6.0f} "
            + " ".join(f"{r['steps'][s]:5.2f}" for s in STEPS)
            + f" {r['ends']:4d} {exp_s:>5s} {r['joints']:3d} {r['conn']:3d}"
            + f" {'yes' if r['tree'] else 'NO':>4s} {r['inside']:6.3f}{metrics} {target:>7s}",
            flush=True,
        )
    scored = [r for r in rows if "cd_b2b" in r]
    print()
    print(
        f"inside fraction: min {min(r['inside'] for r in rows):.3f}, "
        f"meshes below 0.95: {[r['name'] for r in rows if r['inside'] < 0.95]}"
    )
    bad = [
        r["name"]
        for r in rows
        if r["name"] in EXPECTED_ENDS
        and not EXPECTED_ENDS[r["name"]][0] <= r["ends"] <= EXPECTED_ENDS[r["name"]][1]
    ]
    print(f"end points outside the expected range: {bad}")
    for r in rows:
        parts = EXPECTED_PARTS.get(r["name"])
        if parts:
            listed = ", ".join(f"{n} {k}" for k, n in parts.items())
            print(f"  {r['name']:16s} ends {r['ends']}/{sum(parts.values())} expected ({listed})")
    if scored:
        for key in ("cd_j2j", "cd_j2b", "cd_b2b"):
            vals = np.array([r[key] for r in scored])
            no_panda = np.array([r[key] for r in scored if r["name"] != "panda3d_panda"])
            ref = CGAL_MEAN.get(key)
            print(
                f"mean {key.upper():7s} over {len(vals)} rigs: ours {vals.mean():.4f}"
                + (f" (without panda {no_panda.mean():.4f})" if no_panda.size else "")
                + (f"   CGAL MCS {ref:.3f}" if ref else "")
            )
        b2b = float(np.mean([r["cd_b2b"] for r in scored]))
        print(
            f"CD-B2B floor {FLOOR_B2B} -> {'met' if b2b <= FLOOR_B2B else 'MISSED'}; "
            f"aim {AIM_B2B} -> {'met' if b2b <= AIM_B2B else 'not yet'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
