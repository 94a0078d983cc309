"""The menagerie Cassie, edited in code with ``mujoco.MjSpec`` for MJX.

Every edit is a field of :class:`CassieModelConfig`; ``tests/sim/test_cassie_model.py``
checks each edited model against C MuJoCo on the same trajectory.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import mujoco
import numpy as np

from bttamp.sim import cassie_constants as names
from bttamp.sim.assets import load_spec

__all__ = ["CassieModelConfig", "build_model", "foot_geom_ids"]


@dataclasses.dataclass(frozen=True)
class CassieModelConfig:
    """MJX-facing model edits.

    Attributes:
      timestep: physics step, s (menagerie default 0.5 ms).
      iterations: Newton solver iterations (>= 4 is stable for Cassie; 1 diverges).
      ls_iterations: line-search iterations.
      collision: ``"full"`` keeps every menagerie collider (legs collide with each other);
        ``"feet"`` keeps only the two foot capsules against the floor (fastest);
        ``"feet_pelvis"`` also keeps the pelvis colliders so a fall is caught by the floor.
      cone: friction cone, ``"pyramidal"`` (MuJoCo default) or ``"elliptic"``.
      gravity: world gravity; menagerie's scene turns it off, bttamp turns it on.
    """

    timestep: float = 0.0005
    iterations: int = 4
    ls_iterations: int = 8
    collision: Literal["full", "feet", "feet_pelvis"] = "feet_pelvis"
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)  # m/s^2

    def __post_init__(self):
        if self.timestep <= 0:
            raise ValueError(f"CassieModelConfig.timestep must be > 0, got {self.timestep}")
        if self.iterations < 1 or self.ls_iterations < 1:
            raise ValueError("CassieModelConfig.iterations and ls_iterations must be >= 1")
        if self.collision not in ("full", "feet", "feet_pelvis"):
            raise ValueError(
                f"CassieModelConfig.collision must be 'full', 'feet' or 'feet_pelvis', "
                f"got {self.collision!r}"
            )


def _keep_collider(geom: mujoco.MjsGeom, body_name: str, collision: str) -> bool:
    if collision == "full":
        return True
    if body_name in names.FOOT_BODIES:
        return True
    return collision == "feet_pelvis" and body_name == names.PELVIS_BODY


def build_model(config: CassieModelConfig | None = None) -> mujoco.MjModel:
    """Compiles the menagerie Cassie scene with the edits of ``config``.

    The springs, both closed-loop linkages per leg (4 connect equalities), the 10 motors
    with their gears and torque limits, and all sensors are kept as menagerie has them.
    """
    config = CassieModelConfig() if config is None else config
    spec = load_spec(names.ROBOT, names.SCENE_ENTRY)
    # menagerie's scene.xml sets gravity="0 0 0" (a viewer default); bttamp simulates with gravity.
    spec.option.gravity = config.gravity
    spec.option.timestep = config.timestep
    spec.option.iterations = config.iterations
    spec.option.ls_iterations = config.ls_iterations
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.cone = (
        mujoco.mjtCone.mjCONE_PYRAMIDAL
        if config.cone == "pyramidal"
        else mujoco.mjtCone.mjCONE_ELLIPTIC
    )
    for geom in spec.geoms:
        if geom.name == names.FLOOR_GEOM or (geom.contype == 0 and geom.conaffinity == 0):
            continue
        body_name = geom.parent.name
        if not _keep_collider(geom, body_name, config.collision):
            geom.contype, geom.conaffinity = 0, 0
        elif config.collision != "full":
            # Robot colliders touch the floor only (floor conaffinity covers bit 0).
            geom.contype, geom.conaffinity = 1, 0
    return spec.compile()


def foot_geom_ids(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Collision geom ids of the (left, right) foot bodies."""
    out = []
    for body in names.FOOT_BODIES:
        bid = model.body(body).id
        ids = np.flatnonzero(
            (model.geom_bodyid == bid) & ((model.geom_contype | model.geom_conaffinity) > 0)
        )
        if ids.size == 0:
            raise ValueError(f"Cassie model has no collision geom on body {body!r}")
        out.append(ids)
    return out[0], out[1]
