"""The Cassie model used by trajectory optimisation: menagerie Cassie, edited with MjSpec.

The full menagerie model (nq = 35, nv = 32) has a quaternion free joint, two ball-jointed
achilles rods and two passive foot-crank/plantar-rod linkages closed by four ``connect``
equalities, and two spring joints per leg. For the OWS NLP (thesis eq. 3.5) this module
builds the *rigid* model that FROST-style Cassie optimisations use:

- **Floating base as a ZYX-Euler chart**: the free joint becomes slides x, y, z then hinges
  z (yaw), y (pitch), x (roll) on the pelvis, so ``qdot = v`` and collocation needs no
  quaternion algebra (pitch must stay away from +-90 deg).
- **Springs rigid**: the shin (1500 N m/rad) and heel (1250 N m/rad) spring joints are
  deleted, welding those bodies at their spring rest angle (0). Their inertia is kept.
- **Closed loops as holonomic constraints**: each achilles rod (0.157 kg, a ball joint plus a
  ``connect``) becomes the scalar constraint ``|p_hip - p_heel|^2 - L^2 = 0`` between its hip-pitch
  anchor and the heel-spring attachment (L = 0.5012 m, the rod length). The foot-crank and
  plantar-rod bodies (0.245 kg per leg) are deleted: in the menagerie model the foot motor
  drives the foot joint directly and that linkage is a passive follower.

Mass kept: 33.312 - 2 * 0.402 = 32.51 kg. Armature (rotor inertia) stays in M; joint damping
stays in the passive force; both match MuJoCo for this edited model (tests/trajopt).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from bttamp.sim.assets import load_spec
from bttamp.trajopt._tree import KinematicTree, tree_from_mujoco

__all__ = ["CassieTOModel", "LoopConstraint", "cassie_to_spec", "cassie_to_model", "LEGS"]
__all__ += ["FOOT_TOE", "FOOT_HEEL", "FOOT_RADIUS", "FOOT_HALF", "home_configuration"]

LEGS = ("left", "right")
ROD_LENGTH = 0.5012  # m, achilles rod: connect anchor (0.5012, 0, 0) in the rod frame
# Ends of the foot collision capsule in the foot frame (menagerie cassie.xml), and its radius:
FOOT_TOE = (-0.052821, 0.092622, 0.0)  # front end (x = +0.08 m in the world at "home")
FOOT_HEEL = (0.069746, -0.010224, 0.0)
FOOT_RADIUS = 0.02  # m; a flat foot touches the ground with these points at z = radius
FOOT_HALF = 0.5 * float(np.linalg.norm(np.subtract(FOOT_TOE, FOOT_HEEL)))  # m, 0.080
BASE_JOINTS = ("base-x", "base-y", "base-z", "base-yaw", "base-pitch", "base-roll")


class LoopConstraint(NamedTuple):
    """``|FK(body_a, point_a) - FK(body_b, point_b)|^2 - length^2 = 0`` (a rigid rod)."""

    name: str
    body_a: str
    point_a: tuple[float, float, float]  # m, in body_a's frame
    body_b: str
    point_b: tuple[float, float, float]  # m, in body_b's frame
    length: float  # m


class CassieTOModel(NamedTuple):
    """The rigid Cassie tree, its loop constraints and names the NLP needs."""

    mj_model: mujoco.MjModel
    tree: KinematicTree
    loops: tuple[LoopConstraint, ...]  # one achilles rod per leg, LEGS order


def cassie_to_spec() -> tuple[mujoco.MjSpec, tuple[LoopConstraint, ...]]:
    """Edits menagerie Cassie into the rigid TO model; returns the spec and its rod loops."""
    spec = load_spec("agility_cassie", "cassie")
    full = spec.copy().compile()
    for el in list(spec.keys) + list(spec.sensors):  # sized for / naming the full model
        spec.delete(el)
    pelvis = spec.body("cassie-pelvis")
    spec.delete(pelvis.first_joint())  # the free joint
    pelvis.pos = [0.0, 0.0, 0.0]
    for name, typ, axis in zip(
        BASE_JOINTS,
        ["slide"] * 3 + ["hinge"] * 3,
        np.eye(3).tolist() + [[0, 0, 1], [0, 1, 0], [1, 0, 0]],
        strict=True,
    ):
        pelvis.add_joint(
            name=name, type=getattr(mujoco.mjtJoint, f"mjJNT_{typ.upper()}"), axis=axis
        )
    loops = []
    for leg in LEGS:
        for j in ("shin", "heel-spring"):
            spec.delete(spec.joint(f"{leg}-{j}"))
        eq = full.eq(
            next(
                i
                for i in range(full.neq)
                if _eq_bodies(full, i) == (f"{leg}-achilles-rod", f"{leg}-heel-spring")
            )
        )
        loops.append(
            LoopConstraint(
                name=f"{leg}-achilles",
                body_a=f"{leg}-hip-pitch",
                point_a=tuple(float(x) for x in full.body(f"{leg}-achilles-rod").pos),
                body_b=f"{leg}-heel-spring",
                point_b=tuple(float(x) for x in eq.data[3:6]),
                length=float(np.linalg.norm(eq.data[0:3])),
            )
        )
        spec.delete(spec.body(f"{leg}-achilles-rod"))
        spec.delete(spec.body(f"{leg}-foot-crank"))
    for eq in list(spec.equalities):
        spec.delete(eq)
    return spec, tuple(loops)


def _eq_bodies(m: mujoco.MjModel, i: int) -> tuple[str, str]:
    return (m.body(m.eq_obj1id[i]).name, m.body(m.eq_obj2id[i]).name)


def cassie_to_model() -> CassieTOModel:
    """Compiles :func:`cassie_to_spec` (nq = nv = 18, nu = 10) with its tree."""
    spec, loops = cassie_to_spec()
    m = spec.compile()
    return CassieTOModel(mj_model=m, tree=tree_from_mujoco(m), loops=loops)


def home_configuration(model: CassieTOModel) -> np.ndarray:
    """(18,) the menagerie ``home`` keyframe in the TO model's coordinates (base at home)."""
    full = load_spec("agility_cassie", "cassie").compile()
    key = full.key("home").qpos
    q = np.zeros(model.tree.nq)
    q[2] = key[2]
    for j, name in enumerate(model.tree.joint_names):
        if name in BASE_JOINTS:
            continue
        q[model.tree.jnt_qposadr[j]] = key[full.joint(name).qposadr[0]]
    return q
