"""Inverse kinematics (:mod:`geometry.ik`): what one solve costs, as a viewport drag calls it.

    python -m tests.bench.bench_ik [--repeat N]

Median wall and CPU time of one solve, forward kinematics and the pose included, for

- FABRIK on a ten-joint tail (an 11-joint rig: a root and the tail) towards targets in reach, and
  a target out of reach (the closed-form straight chain);
- FABRIK on a ten-joint chain of the mannequin's 66-joint artist rig (shared data
  ``m2m_human_male``: pelvis to the left index finger) and two-bone IK of its left arm;
- holding both pinned feet after a hip move (:func:`geometry.ik.hold_pins`).

The machine has 2 shared cores: report ``uptime`` with the numbers and compare within one run.

References
----------
Aristidou and Lasenby (2011), "FABRIK: A fast, iterative solver for the Inverse Kinematics
problem".
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from geometry.ik import fabrik_ik, hold_pins, pins_from_pose, two_bone_ik
from geometry.io.rignet import read_rignet
from geometry.rig import Pose, Rig, forward_kinematics, frames_from_positions

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


def median_ms(fn: Callable[[], object], repeat: int) -> str:
    """``"wall W ms, CPU C ms"``: the medians of ``repeat`` calls after a warm-up call (the CPU
    time leaves out the waits for a core that other processes cause)."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return f"wall {1e3 * np.median(wall):.3f} ms, CPU {1e3 * np.median(cpu):.3f} ms"


def tail_rig(n: int = 10) -> Rig:
    pos = np.zeros((n + 1, 3))
    pos[1:, 2] = -0.1 * np.arange(1, n + 1)
    return Rig(tuple(f"t{i}" for i in range(n + 1)), np.arange(n + 1) - 1,
               frames_from_positions(pos))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    rig = tail_rig()
    pose = Pose.identity(rig.n_joints)
    for target in ([0.3, 0.4, -0.5], [0.0, -0.6, -0.2], [0.5, 0.0, 0.1]):
        t = np.array(target)
        new = fabrik_ik(rig, pose, 10, t)
        err = np.linalg.norm(forward_kinematics(rig, new)[10, :3, 3] - t)
        ms = median_ms(lambda t=t: fabrik_ik(rig, pose, 10, t), args.repeat)
        print(f"FABRIK, 10-joint tail, target {target}: {ms} (end {err:.2e} from it)")
    far = np.array([0.0, 1.5, -1.5])
    print(f"FABRIK, 10-joint tail, out of reach: "
          f"{median_ms(lambda: fabrik_ik(rig, pose, 10, far), args.repeat)}")
    path = DATA / "rigs" / "m2m_human_male_rig.txt"
    if not path.is_file():
        print(f"skipped: shared data not found at {DATA} (the mannequin's rig)")
        return 0
    human = read_rignet(path)
    ix = human.index
    pose = Pose.identity(human.n_joints)
    p0 = forward_kinematics(human, pose)[:, :3, 3]
    end, start = ix("index_02_l"), ix("pelvis")
    t = p0[end] + np.array([-0.2, 0.3, 0.3])
    print(f"FABRIK, mannequin pelvis..index_02_l (10 joints of 66): "
          f"{median_ms(lambda: fabrik_ik(human, pose, end, t, start=start), args.repeat)}")
    hand = ix("hand_l")
    t = p0[ix("upperarm_l")] + np.array([0.1, -0.3, 0.25])
    pole = p0[ix("lowerarm_l")] + np.array([0.0, 0.0, -0.5])
    print(f"two-bone IK, mannequin left arm: "
          f"{median_ms(lambda: two_bone_ik(human, pose, hand, t, pole=pole), args.repeat)}")
    pins = pins_from_pose(human, pose, [ix("foot_l"), ix("foot_r")])
    moved = Pose(pose.rotations, [0.02, -0.1, 0.05], pose.stretch)
    print(f"hold two pinned feet after a hip move: "
          f"{median_ms(lambda: hold_pins(human, moved, pins), args.repeat)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
