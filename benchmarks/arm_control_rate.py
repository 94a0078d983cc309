"""Control-loop rate of the arm skills with the simulation in the loop, C MuJoCo on CPU.

The loop under test ticks a behavior tree of skills every physics step (2 ms: a 500 Hz
control rate) and steps the full assembly scene (UR10e, gripper in hand, rack, driver, module,
nuts, connectors in storage). Rates are simulated control ticks per wall-clock second:

| row | what runs per tick |
| --- | --- |
| bare mj_step | ``mujoco.mj_step`` alone (the baseline) |
| world.step, holding | servo + payload feed-forward + thread events + ``mj_step`` |
| <skill> | ``HostTree.tick`` (the skill's update, its planning on the first tick) + world.step |

Each row prints its rate, the ratio to the 500 Hz target (>= 1: faster than real time) and the
ratio to bare stepping. Run: ``MENAGERIE_ROOT=... .venv/bin/python benchmarks/arm_control_rate.py``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import mujoco
import numpy as np

from bttamp.manipulation import ArmKinematics, ArmWorld, make_host_tree, se3, tick_until_done
from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

TARGET_HZ = 500.0
DOWN = np.diag([1.0, -1.0, -1.0])
TREES = {
    "JointMove": '<JointMove configuration="reach"/>',
    "CartesianMove": '<CartesianMove target="goal"/>',
    "CompliantMove": '<Sequence><CartesianMove target="above"/><CompliantMove target="press" '
    'wrench="0;0;-8;0;0;0" force_axes="0;0;1;0;0;0"/></Sequence>',
    "Joint+Cartesian+ZeroFT": '<Sequence><JointMove configuration="reach"/><ZeroForceTorque/>'
    '<CartesianMove target="goal"/><JointMove configuration="home"/></Sequence>',
}


def bare_rate(scene, steps: int) -> float:
    d = scene.home_data()
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(scene.model, d)
    return steps / (time.perf_counter() - t)


def hold_rate(world, steps: int) -> float:
    t = time.perf_counter()
    for _ in range(steps):
        world.step()
    return steps / (time.perf_counter() - t)


def skill_rate(scene, kin, xml: str) -> tuple[float, int, str]:
    w = ArmWorld(scene, kin)
    w.advance(0.1)
    w.frames.set_configuration("reach", K.HOME_Q + np.array([0.4, 0.2, -0.3, 0.2, 0.3, 0.5]))
    w.frames.add_frame("goal", se3([0.5, 0.25, 0.3], DOWN))
    w.frames.add_frame("above", se3([0.45, 0.3, 0.01], DOWN))
    w.frames.add_frame("press", se3([0.45, 0.3, -0.01], DOWN))
    tree = make_host_tree(
        f'<root BTCPP_format="4"><BehaviorTree ID="B">{xml}</BehaviorTree></root>', w
    )
    t0, n0 = time.perf_counter(), w.data.time
    status = tick_until_done(tree, w, 20.0)
    ticks = round((w.data.time - n0) / w.dt) + 1
    return ticks / (time.perf_counter() - t0), ticks, status.name


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000, help="steps for the two baselines")
    args = p.parse_args()
    warnings.filterwarnings("ignore", "Attach conflict")
    scene = make_arm_scene(ArmSceneConfig(tool_in_hand=K.GRIPPER))
    kin = ArmKinematics()
    bare = bare_rate(scene, args.steps)
    rows = [("bare mj_step (baseline)", bare, args.steps, "-")]
    rows.append(
        ("world.step, holding", hold_rate(ArmWorld(scene, kin), args.steps), args.steps, "-")
    )
    for name, xml in TREES.items():
        rows.append((name, *skill_rate(scene, kin, xml)))
    print(f"scene: full assembly scene, nv={scene.model.nv}, timestep {scene.model.opt.timestep} s")
    print(f"{'loop':28s} {'ticks/s':>9s} {'ticks':>7s} {'/500 Hz':>8s} {'/bare':>7s}  status")
    for name, rate, n, status in rows:
        print(f"{name:28s} {rate:9.0f} {n:7d} {rate / TARGET_HZ:8.2f} {rate / bare:7.3f}  {status}")


if __name__ == "__main__":
    main()
