"""bttamp: task and motion planning with behavior trees, in JAX and MuJoCo MJX.

Rooms (see DESIGN.md): ``bt`` behavior trees, ``templates`` reduced-order
models, ``synthesis`` GR(1) games, ``trajopt`` trajectory optimisation,
``control`` tracking controllers, ``estimation`` state estimators,
``locomotion`` the jitted push-recovery stack, ``manipulation`` the assembly
framework, ``sim`` MuJoCo/MJX models, ``experiments`` thesis figures/tables.
"""

__version__ = "0.1.0"
