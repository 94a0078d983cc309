"""Experiments: one module per thesis figure or table, each run by ``bttamp run CONFIG``.

A module defines ``Config`` (a :class:`bttamp.config.ExperimentConfig`) and
``run(cfg, out) -> dict``. It is registered here by name and imported lazily,
so ``bttamp list`` stays fast.
"""

EXPERIMENTS: dict[str, str] = {
    "push_demo": "bttamp.experiments.push_demo",
    "riekf_walk": "bttamp.experiments.riekf_walk",
    "gait_library": "bttamp.experiments.gait_library",
    "insertion_table": "bttamp.experiments.insertion_table",
    "insertion_mjx": "bttamp.experiments.insertion_mjx",
    "walk_steady": "bttamp.experiments.walk_steady",
    "walk_step": "bttamp.experiments.walk_step",
    "walk_sweep": "bttamp.experiments.walk_sweep",
    "walk_footsteps": "bttamp.experiments.walk_footsteps",
    "assembly_task": "bttamp.experiments.assembly_task",
}
