"""Sketch posing accuracy: does a limb drawn on screen end up where it was drawn?

Run: ``python -m tests.bench.bench_posing [--trials 3] [--seed 0] [--rig NAME ...]``
(needs ../shared/data; ``--synthetic-only`` runs the generated rigs alone).

Every limb chain of three or more joints (:func:`geometry.sketch.limb_chains`) of every rig in
``../shared/data/rigs``, and of two rigs generated here from a seed (so that nothing is tuned to
the shared characters), is posed to a target and the target is drawn as a user would:

- **view plane**: the target lays the chain in a plane, each bone turned 30-80 degrees (either
  way) from the one before (the first from its rest direction); the camera looks at that plane
  side-on.  One view stroke.
- **3D**: each bone turned 30-80 degrees about a random axis from the one before; the view
  stroke is drawn from the side (looking along the world's -x), the shadow stroke from above
  (looking down at the ground plane under the rig's lowest joint).

The strokes are the target chain (and its ground shadow) projected with a 1200x900 perspective
camera of 30 degrees framing the chain so that its median bone is about 48 px long (less when
the chain would not fit), sampled every 2.5 px along the path as mouse moves deliver them, with
hand jitter (a smoothed random offset of about 1 px, then rounded to whole pixels).  Each stroke
goes through the controller's steps (:mod:`app.controllers.sketch_controller`): the view stroke
through :func:`geometry.posing.stroke_polyline` and :func:`geometry.posing.release_pose`, the
shadow stroke through :func:`geometry.posing.stroke_polyline`,
:func:`geometry.posing.shadow_depth` and :func:`geometry.posing.chain_pose`.  The error of a
chain is the mean distance of its joints to the target over the chain's length.

``before`` is the path the controller took until the corner-keeping fit and the depth from
bone lengths: the NURBS stroke curve with the first-crossing fit
(:func:`geometry.sketch.fit_chain_to_curve`) and the ray/shadow crossings
(:func:`geometry.posing.shadow_depth_curve`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.bones import pose_from_chain_positions
from geometry.camera import CameraState
from geometry.io.rignet import read_rignet
from geometry.polyline import polyline_length, resample_polyline
from geometry.posing import (
    chain_pose,
    joint_positions,
    release_pose,
    shadow_depth,
    shadow_depth_curve,
    stroke_curve,
    stroke_polyline,
)
from geometry.rig import Pose, Rig, frames_from_positions
from geometry.sketch import extend_chain, fit_chain_to_curve, limb_chains

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
WIDTH, HEIGHT = 1200, 900
VIEW_ANGLE = 30.0
BONE_PX = 48.0
SAMPLE_PX = 2.5
JITTER_PX = 1.0
TURN_DEG = (30.0, 80.0)
UP = np.array([0.0, 1.0, 0.0])
SIDE = np.array([-1.0, 0.0, 0.0])
#: targets of the mean error over limb length, and of every chain's
TARGET_VIEW, TARGET_3D, TARGET_WORST = 0.01, 0.02, 0.05


@dataclass(frozen=True)
class Case:
    """One posed chain and its strokes."""

    chain: np.ndarray
    target: np.ndarray  # (k, 3) joint positions
    view_px: np.ndarray
    view_camera: CameraState
    shadow_px: np.ndarray | None = None
    shadow_camera: CameraState | None = None
    height: float = 0.0


def camera_looking(center: np.ndarray, forward: np.ndarray, px_per_unit: float,
                   view_up: np.ndarray = UP) -> CameraState:
    """A perspective camera looking along ``forward`` at ``center``, ``px_per_unit`` there."""
    half = HEIGHT / 2 / px_per_unit
    dist = half / np.tan(np.radians(VIEW_ANGLE) / 2)
    eye = center - dist * forward / np.linalg.norm(forward)
    return CameraState(tuple(eye), tuple(center), tuple(view_up), VIEW_ANGLE, WIDTH, HEIGHT)


def mouse_stroke(camera: CameraState, path: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Pixels of a 3D polyline as a shaky hand and a mouse would deliver them."""
    px = camera.project(path)
    n = max(int(polyline_length(px) / SAMPLE_PX), 2) + 1
    px = resample_polyline(px, n)
    noise = rng.normal(0.0, 1.0, (n + 4, 2))
    noise = (noise[:-4] + noise[1:-3] + noise[2:-2] + noise[3:-1] + noise[4:]) / np.sqrt(5)
    return np.round(px + JITTER_PX * noise)


def px_scale(lengths: np.ndarray) -> float:
    """Pixels per world unit: the median bone ~BONE_PX, the chain within the window."""
    return min(BONE_PX / float(np.median(lengths)), 0.8 * HEIGHT / float(lengths.sum()))


def turned(direction: np.ndarray, axis: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    angle = np.radians(rng.uniform(*TURN_DEG)) * rng.choice([-1.0, 1.0])
    return Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).apply(direction)


def view_case(rest: np.ndarray, chain: np.ndarray, rng: np.random.Generator) -> Case:
    pts = rest[chain]
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    d = (pts[1] - pts[0]) / lengths[0]
    normal = SIDE - (SIDE @ d) * d  # the plane holds the first bone, seen as side-on as it goes
    if np.linalg.norm(normal) < 0.3:
        normal = UP - (UP @ d) * d
    normal /= np.linalg.norm(normal)
    target = [pts[0]]
    for length in lengths:
        d = turned(d, normal, rng)
        target.append(target[-1] + length * d)
    target = np.array(target)
    up = UP if abs(UP @ normal) < 0.9 else np.array([0.0, 0.0, 1.0])
    cam = camera_looking(target.mean(axis=0), normal, px_scale(lengths), up)
    return Case(chain, target, mouse_stroke(cam, target, rng), cam)


def space_case(rest: np.ndarray, chain: np.ndarray, height: float,
               rng: np.random.Generator) -> Case:
    pts = rest[chain]
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    d = (pts[1] - pts[0]) / lengths[0]
    target = [pts[0]]
    for length in lengths:
        axis = np.cross(d, rng.normal(size=3))
        d = turned(d, axis, rng)
        target.append(target[-1] + length * d)
    target = np.array(target)
    scale = px_scale(lengths)
    view = camera_looking(target.mean(axis=0), SIDE, scale)
    shadow = target.copy()
    shadow[:, 1] = height
    top = camera_looking(shadow.mean(axis=0), -UP, scale, np.array([0.0, 0.0, -1.0]))
    return Case(chain, target, mouse_stroke(view, target, rng), view,
                mouse_stroke(top, shadow, rng), top, height)


# -- the two paths through the controller's steps ----------------------------------------------


def _old_chain_pose(rig: Rig, pose: Pose, chain: np.ndarray, curve: np.ndarray) -> Pose:
    fitted = fit_chain_to_curve(joint_positions(rig, pose)[chain], curve)
    return pose_from_chain_positions(rig, chain, fitted, base_pose=pose)


def pose_before(rig: Rig, case: Case) -> Pose:
    """The controller's calls until the corner-keeping fit (NURBS curve, ray/shadow crossing)."""
    pose = Pose.identity(rig.n_joints)
    pos = joint_positions(rig, pose)
    _, _, forward = case.view_camera.frame()
    start = pos[case.chain[0]]
    curve = stroke_curve(case.view_px, case.view_camera, point=start, normal=forward, nurbs=True)
    full = extend_chain(case.chain, pos, rig.parents, limb_chains(rig.parents), curve,
                        normal=forward)
    pose = _old_chain_pose(rig, pose, full, curve)
    if case.shadow_px is None or case.shadow_camera is None:
        return pose
    view_curve = curve - curve[0] + start
    ground = stroke_curve(case.shadow_px, case.shadow_camera, point=UP * case.height, normal=UP,
                          nurbs=True)
    depth = shadow_depth_curve(view_curve, case.view_camera, ground, start, up=UP,
                               height=case.height)
    return _old_chain_pose(rig, pose, full, depth)


def pose_after(rig: Rig, case: Case) -> Pose:
    """The controller's calls now (:mod:`app.controllers.sketch_controller`)."""
    pose = Pose.identity(rig.n_joints)
    pos = joint_positions(rig, pose)
    _, _, forward = case.view_camera.frame()
    start = pos[case.chain[0]]
    curve = stroke_polyline(case.view_px, case.view_camera, point=start, normal=forward)
    pose, full = release_pose(rig, pose, pos, limb_chains(rig.parents), case.chain, curve,
                              normal=forward)
    if case.shadow_px is None or case.shadow_camera is None:
        return pose
    view_curve = curve - curve[0] + start
    ground = stroke_polyline(case.shadow_px, case.shadow_camera, point=UP * case.height,
                             normal=UP)
    depth = shadow_depth(view_curve, case.view_camera, ground,
                         joint_positions(rig, pose)[full], up=UP, height=case.height)
    pose, _ = chain_pose(rig, pose, full, depth.positions)
    return pose


PATHS: dict[str, Callable[[Rig, Case], Pose]] = {"before": pose_before, "after": pose_after}


def chain_error(rig: Rig, pose: Pose, case: Case) -> float:
    got = joint_positions(rig, pose)[case.chain]
    err = np.linalg.norm(got - case.target, axis=1).mean()
    return float(err / polyline_length(case.target))


# -- rigs -----------------------------------------------------------------------------------------


def synthetic_rig(seed: int) -> Rig:
    """A made-up creature: a spine, limbs of 3-6 joints off it and a long tail, random lengths."""
    rng = np.random.default_rng(seed)
    pos = [np.array([0.0, 1.0, 0.0])]
    parents = [-1]
    spine = [0]
    for _ in range(4):
        pos.append(pos[-1] + rng.uniform(0.1, 0.3) * np.array([0, 0.3, 1.0]))
        parents.append(spine[-1])
        spine.append(len(pos) - 1)
    starts = [spine[1], spine[1], spine[3], spine[3], spine[4], 0]
    for k, at in enumerate(starts):
        n = 9 if at == 0 else int(rng.integers(3, 7))
        d = rng.normal(size=3)
        d[1] = -abs(d[1]) if k < 4 else abs(d[1])
        parent = at
        for _ in range(n - 1):
            d = d / np.linalg.norm(d) + 0.4 * rng.normal(size=3)
            pos.append(pos[parent] + rng.uniform(0.05, 0.35) * d / np.linalg.norm(d))
            parents.append(parent)
            parent = len(pos) - 1
    p = np.array(pos)
    return Rig(tuple(f"j{i}" for i in range(len(p))), np.array(parents), frames_from_positions(p))


def load_rigs(names: list[str], synthetic_only: bool) -> dict[str, Rig]:
    rigs: dict[str, Rig] = {}
    if not synthetic_only and (DATA / "rigs").is_dir():
        for path in sorted((DATA / "rigs").glob("*_rig.txt")):
            name = path.name.removesuffix("_rig.txt")
            if not names or name in names:
                rigs[name] = read_rignet(path)
    for seed in (101, 202):
        if not names or f"synthetic_{seed}" in names:
            rigs[f"synthetic_{seed}"] = synthetic_rig(seed)
    return rigs


def run(rigs: dict[str, Rig], trials: int, seed: int, paths: list[str]) -> dict[str, np.ndarray]:
    """Print per rig and chain the error of each path; the errors, per mode and path."""
    errors: dict[str, list[float]] = {f"{m} {p}": [] for m in ("view", "3d") for p in paths}
    head = "  ".join(f"{m} {p:>6}" for m in ("view", "3d") for p in paths)
    print(f"{'rig / chain (start joint, joints)':<44} {head}")
    for r, (name, rig) in enumerate(rigs.items()):
        rest = joint_positions(rig, Pose.identity(rig.n_joints))
        height = float(rest[:, 1].min() - 0.02 * np.ptp(rest, axis=0).max())
        rig_err: dict[str, list[float]] = {k: [] for k in errors}
        for c, chain in enumerate(ch for ch in limb_chains(rig.parents) if len(ch) >= 3):
            rng = np.random.default_rng([seed, r, c])
            row: dict[str, float] = {}
            for mode in ("view", "3d"):
                cases = [view_case(rest, chain, rng) if mode == "view"
                         else space_case(rest, chain, height, rng) for _ in range(trials)]
                for p in paths:
                    e = float(np.mean([chain_error(rig, PATHS[p](rig, cs), cs) for cs in cases]))
                    row[f"{mode} {p}"] = e
                    rig_err[f"{mode} {p}"].append(e)
                    errors[f"{mode} {p}"].append(e)
            label = f"  {rig.names[int(chain[0])][:34]} ({len(chain)})"
            print(f"{label:<44} " + "  ".join(f"{100 * row[k]:10.2f}%" for k in errors))
        print(f"{name + ' mean':<44} " + "  ".join(
            f"{100 * np.mean(rig_err[k]):10.2f}%" for k in errors))
    return {k: np.array(v) for k, v in errors.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3, help="random targets per chain and mode")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rig", nargs="*", default=[], help="only these rigs (file stem)")
    ap.add_argument("--synthetic-only", action="store_true")
    ap.add_argument("--after-only", action="store_true", help="skip the old path")
    args = ap.parse_args(argv)
    rigs = load_rigs(args.rig, args.synthetic_only)
    if not rigs:
        print(f"skipped: no rigs (shared data not found at {DATA})")
        return 0
    paths = ["after"] if args.after_only else ["before", "after"]
    errors = run(rigs, args.trials, args.seed, paths)
    print()
    for k, e in errors.items():
        print(f"{k:<12}: mean {100 * e.mean():6.2f}%  median {100 * np.median(e):6.2f}%  "
              f"worst {100 * e.max():6.2f}%  chains over 5%: {int((e > 0.05).sum())}/{e.size}")
    view, space = errors["view after"], errors["3d after"]
    ok = (view.mean() <= TARGET_VIEW and space.mean() <= TARGET_3D
          and max(view.max(), space.max()) <= TARGET_WORST)
    print("within the targets" if ok else
          f"MISSED a target (mean view <= {TARGET_VIEW:.0%}, 3D <= {TARGET_3D:.0%}, "
          f"every chain <= {TARGET_WORST:.0%})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
