"""Locomotion keyframes and the keyframe transition map T_SE (thesis definitions 3.3.2-3.3.3).

A keyframe k = (sagittal cell, lateral cell, stance foot) (definition 3.3.2) is the apex state of
one walking step. A system action a_sys = (sagittal target cell, lateral target cell, step length
class, step width class); an environment action p_env is a perturbation that puts the CoM at the
centre of a (sagittal, lateral) cell at the keyframe instant, or none (-1, -1).

T_SE(k^c, a_sys, p_env), computed from the PIPM solutions:
1. the keyframe state is the centre of k's cells, or of p_env's cells when p_env is given
   (T_SE(k, a, p) = T_SE(apply_perturbation(k, p), a, none));
2. sagittal: the next foot is `length` ahead; the next sagittal keyframe is the target cell's
   centre; the contact switch and (t1, t2) follow from _switching.sagittal_switch;
3. lateral: the lateral CoM is propagated t1 on the current foot, t2 on the next (the same timing,
   §3.3.1). Where the next foot goes depends on TransitionConfig.lateral_mode:
   - "width" (default): `width` to the swing-leg side (negative width = crossed legs);
   - "eq33": where eq. 3.3 puts it to reach the target cell's lateral velocity (§3.3.1: "the next
     lateral foot placement can be computed" from the timing); the width class is then a label
     that `width_matches` checks (the class whose distance is nearest to the eq. 3.3 width);
4. the stance foot alternates. The next lateral cell comes from the dynamics; `lateral_matches`
   says whether it is the action's lateral target, and `width_for_target` is the width that eq. 3.3
   needs to hit the target's lateral velocity (in both modes).

Lateral cells are expressed in the frame of the stance foot: positive offset/velocity point away
from the stance foot, toward the side the CoM is on (stance_sign).
"""

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from bttamp.templates._partition import PartitionSpec, cell_centre, cell_of, nominal_cell
from bttamp.templates._pipm import pipm_flow
from bttamp.templates._stance import RIGHT, stance_sign
from bttamp.templates._switching import lateral_foot_placement, lateral_step, sagittal_switch

LENGTH_NAMES = ("small", "medium", "large")  # step length classes I
WIDTH_NAMES = ("small", "medium", "large")  # step width classes W
LATERAL_MODES = ("width", "eq33")


class Keyframe(NamedTuple):
    """Definition 3.3.2: K = R_s x R_l x F_st."""

    sagittal: jnp.ndarray  # () int32 flat sagittal cell
    lateral: jnp.ndarray  # () int32 flat lateral cell
    stance: jnp.ndarray  # () int32 LEFT (0) or RIGHT (1)


class Action(NamedTuple):
    """a_sys in R_s x R_l x I x W (§3.3.2)."""

    sagittal: jnp.ndarray  # () int32 target sagittal cell
    lateral: jnp.ndarray  # () int32 target lateral cell
    length: jnp.ndarray  # () int32 step length class index
    width: jnp.ndarray  # () int32 step width class index


@dataclasses.dataclass(frozen=True)
class TransitionConfig:
    """Maps the step length/width classes to distances. Defaults suit Cassie at h_apex ~ 0.9 m."""

    step_lengths: tuple[float, ...] = (0.15, 0.30, 0.45)  # m, classes small, medium, large
    step_widths: tuple[float, ...] = (0.15, 0.25, 0.35)  # m, foot-to-foot lateral distance
    lateral_mode: str = "width"  # "width": the class width; "eq33": eq. 3.3 foot (module doc)

    def __post_init__(self):
        for name in ("step_lengths", "step_widths"):
            vals = getattr(self, name)
            if len(vals) < 1 or any(not isinstance(x, int | float) for x in vals):
                raise ValueError(f"TransitionConfig.{name}: expected a non-empty tuple of floats")
        if self.lateral_mode not in LATERAL_MODES:
            raise ValueError(
                f"TransitionConfig.lateral_mode: expected one of {LATERAL_MODES}, "
                f"got {self.lateral_mode!r}"
            )
        if any(x == 0.0 for x in self.step_lengths):
            raise ValueError("TransitionConfig.step_lengths: a step length of 0 has no switch")


def keyframe_index(k: Keyframe, n_sag: int, n_lat: int):
    """Flat keyframe index (sagittal * n_lat + lateral) * 2 + stance, int32."""
    del n_sag
    return ((k.sagittal * n_lat + k.lateral) * 2 + k.stance).astype(jnp.int32)


def keyframe_from_index(index, n_sag: int, n_lat: int) -> Keyframe:
    """Inverse of keyframe_index."""
    del n_sag
    index = jnp.asarray(index)
    s = (index // 2) // n_lat
    return Keyframe(s.astype(jnp.int32), ((index // 2) % n_lat).astype(jnp.int32), index % 2)


def action_index(a: Action, n_sag: int, n_lat: int, n_len: int, n_wid: int):
    """Flat action index ((sagittal * n_lat + lateral) * n_len + length) * n_wid + width."""
    del n_sag
    return (((a.sagittal * n_lat + a.lateral) * n_len + a.length) * n_wid + a.width).astype(
        jnp.int32
    )


def action_from_index(index, n_sag: int, n_lat: int, n_len: int, n_wid: int) -> Action:
    """Inverse of action_index."""
    del n_sag
    index = jnp.asarray(index)
    w, rest = index % n_wid, index // n_wid
    ln, rest = rest % n_len, rest // n_len
    return Action(rest // n_lat, rest % n_lat, ln, w)


def is_steady_state(k: Keyframe, sag: PartitionSpec, lat: PartitionSpec):
    """Definition 3.3.3: sagittal position z (any velocity) and lateral velocity zero (any position).

    'z' and 'zero' are the cells holding the nominal sagittal/lateral apex states, at any resolution.
    """
    sag_pos, _ = nominal_cell(sag)
    _, lat_vel = nominal_cell(lat)
    return (k.sagittal // sag.n_vel == sag_pos) & (k.lateral % lat.n_vel == lat_vel)


def steady_state_keyframe(sag: PartitionSpec, lat: PartitionSpec, stance=RIGHT) -> Keyframe:
    """The nominal steady-state keyframe ((z, nominal v)_s, (nominal offset, zero)_l, stance)."""
    i, j = nominal_cell(sag)
    p, q = nominal_cell(lat)
    i32 = jnp.int32
    return Keyframe((i * sag.n_vel + j).astype(i32), (p * lat.n_vel + q).astype(i32), i32(stance))


def apply_perturbation(k: Keyframe, p_sagittal, p_lateral) -> Keyframe:
    """p_env: move the CoM to the centre of cells (p_sagittal, p_lateral); -1 means no perturbation."""
    s = jnp.where(jnp.asarray(p_sagittal) >= 0, p_sagittal, k.sagittal).astype(jnp.int32)
    lt = jnp.where(jnp.asarray(p_lateral) >= 0, p_lateral, k.lateral).astype(jnp.int32)
    return Keyframe(s, lt, k.stance)


class Transition(NamedTuple):
    """Result of T_SE for one (k^c, a_sys, p_env)."""

    next: Keyframe  # k^n
    feasible: jnp.ndarray  # () bool: the sagittal switch exists and both halves end
    lateral_matches: jnp.ndarray  # () bool: next lateral cell == the action's lateral target
    t1: jnp.ndarray  # () s
    t2: jnp.ndarray  # () s
    x_switch: jnp.ndarray  # () sagittal CoM at the switch, relative to the current foot, m
    lateral_delta: jnp.ndarray  # () next lateral CoM offset from the next foot (stance frame), m
    lateral_v: jnp.ndarray  # () next lateral velocity (stance frame), m/s
    width_for_target: jnp.ndarray  # () step width that eq. 3.3 needs for the lateral target, m
    width_matches: jnp.ndarray  # () bool: width_for_target is nearest to the action's width class


def transition(
    sag: PartitionSpec,
    lat: PartitionSpec,
    lengths,
    widths,
    k: Keyframe,
    a: Action,
    p_sagittal=-1,
    p_lateral=-1,
    lateral_mode: str = "width",
) -> Transition:
    """T_SE(k^c, a_sys, p_env) from the PIPM solutions (see the module docstring).

    Args:
      sag, lat: partitions (a common omega is assumed). lengths, widths: (n_len,), (n_wid,) class
        distances in m (TransitionConfig). k, a: keyframe and action. p_sagittal, p_lateral: p_env
        cells, -1 for none. lateral_mode: "width" or "eq33" (static; see the module docstring).
    """
    if lateral_mode not in LATERAL_MODES:
        raise ValueError(f"lateral_mode: expected one of {LATERAL_MODES}, got {lateral_mode!r}")
    k = apply_perturbation(k, p_sagittal, p_lateral)
    omega = sag.omega
    lengths, widths = jnp.asarray(lengths), jnp.asarray(widths)
    dx0, vx0 = cell_centre(sag, k.sagittal)
    dx1, vx1 = cell_centre(sag, a.sagittal)
    sw = sagittal_switch(dx0, vx0, dx1, vx1, lengths[a.length], omega)
    s = stance_sign(k.stance)
    dl0, vl0 = cell_centre(lat, k.lateral)
    _, vl_target = cell_centre(lat, a.lateral)
    y_s, v_s = pipm_flow(s * dl0, s * vl0, omega, sw.t1)  # lateral at the switch (same timing)
    t2 = jnp.where(sw.feasible, sw.t2, 1.0)  # eq. 3.3 needs t2 > 0
    foot_target = lateral_foot_placement(y_s, v_s, omega, t2, -s * vl_target)  # eq. 3.3
    if lateral_mode == "width":
        foot = s * widths[a.width]  # swing foot to the swing-leg side (world lateral axis)
    else:
        foot = foot_target
    step = lateral_step(s * dl0, s * vl0, sw.t1, sw.t2, foot, omega)
    dl1, vl1 = -s * step.delta_next, -s * step.v_next  # next stance frame (sign flips)
    nxt = Keyframe(
        cell_of(sag, dx1, vx1).astype(jnp.int32),
        cell_of(lat, dl1, vl1).astype(jnp.int32),
        (1 - k.stance).astype(jnp.int32),
    )
    nearest = jnp.argmin(jnp.abs(widths - s * foot_target))
    return Transition(
        next=nxt,
        feasible=sw.feasible,
        lateral_matches=nxt.lateral == a.lateral,
        t1=sw.t1,
        t2=sw.t2,
        x_switch=sw.x,
        lateral_delta=dl1,
        lateral_v=vl1,
        width_for_target=s * foot_target,
        width_matches=nearest == a.width,
    )


def transition_table(sag: PartitionSpec, lat: PartitionSpec, config: TransitionConfig):
    """T_SE over every (keyframe, action) pair with p_env = none, as arrays for the keyframe game.

    Returns a dict of arrays of shape (n_keyframes, n_actions): 'next' (int32 flat next keyframe,
    -1 where infeasible) and every other Transition field ('feasible', 'lateral_matches',
    'width_matches', 't1', 't2', 'x_switch', 'lateral_delta', 'lateral_v', 'width_for_target'),
    each (n_keyframes, n_actions). Indices
    follow keyframe_index / action_index. Perturbed transitions: use the row of
    apply_perturbation(k, p).
    """
    lengths, widths = jnp.asarray(config.step_lengths), jnp.asarray(config.step_widths)
    return _table(sag, lat, lengths, widths, config.lateral_mode)


@functools.partial(jax.jit, static_argnums=4)
def _table(sag, lat, lengths, widths, lateral_mode):
    n_s, n_l = sag.n_cells, lat.n_cells
    n_len, n_wid = lengths.shape[0], widths.shape[0]
    ks = keyframe_from_index(jnp.arange(n_s * n_l * 2), n_s, n_l)
    acts = action_from_index(jnp.arange(n_s * n_l * n_len * n_wid), n_s, n_l, n_len, n_wid)

    def one(k, a):
        return transition(sag, lat, lengths, widths, k, a, lateral_mode=lateral_mode)

    tr = jax.vmap(lambda k: jax.vmap(lambda a: one(k, a))(acts))(ks)
    nxt = keyframe_index(tr.next, n_s, n_l)
    return {
        "next": jnp.where(tr.feasible, nxt, -1),
        "feasible": tr.feasible,
        "lateral_matches": tr.lateral_matches,
        "width_matches": tr.width_matches,
        "t1": tr.t1,
        "t2": tr.t2,
        "x_switch": tr.x_switch,
        "lateral_delta": tr.lateral_delta,
        "lateral_v": tr.lateral_v,
        "width_for_target": tr.width_for_target,
    }
