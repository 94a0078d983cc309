"""Primitive-tracking controller: the virtual-constraint PD law (thesis §3.4.1, eq. 3.8-3.10)
with the desired outputs taken from a one-walking-step (OWS) motion primitive itself.

The thesis' controller "transformed [the whole-body trajectory of a motion primitive] into the
desired control variables gamma_d" of Table 3.1 and regulated them by PD with static gravity
compensation. Here, for one primitive of two single-stance domains j = 0, 1 (stance leg ``st``
in domain 0, the other leg in domain 1):

1. **Knots** (host, :func:`primitive_outputs`): the nine outputs of Table 3.1 (eq. 3.8 order,
   :func:`bttamp.control.virtual_outputs`, heading 0) and their rates ``J qvel`` are evaluated
   on the primitive's stage points mapped to the full model (springs at rest: the TO legs are
   rigid), with the domain's stance leg.
2. **Desired outputs** (:func:`reference_at`): a cubic Hermite curve in the domain time
   through every stage point's (y, dy/dt) - C1 in time, as FROST's Bezier fits of a
   primitive are - so y_d(t), dy_d/dt(t), d2y_d/dt2(t) inside each domain; outside [0, T_j]
   the end value is held at zero rate. With ``swing_path="direct"`` (the default) the swing
   leg's five outputs skip the stage points between the domain's first and last
   (:func:`swing_direct`). The primitive's joint torques u_TO(t) are interpolated
   linearly between stage points (the collocation's piecewise-linear control).
3. **Domain switch** at the actual touch-down: the swing foot in contact
   (:func:`bttamp.control.foot_in_contact`) after ``touchdown_phase`` T_0, or ``max_phase``
   T_0 without contact; domain 1's clock starts there.
4. **Law** (eq. 3.9-3.10, the walking controller's output-to-joint map): e = y - y_d,
   de = dy - dy_d, mapped to the 9 controlled joints through the output Jacobian on the
   stance manifold (stance foot flat, stance ankle fixed), then
   ``tau = -K_P e_q - K_D de_q + tau_ff`` with the feed-forward

   - ``"gravity"``: static gravity compensation of the reduced model (the thesis' choice),
   - ``"primitive"``: the primitive's own joint torques u_TO(t) on the controlled joints,
   - ``"none"``;

   plus, optionally, ``accel_feedforward`` Mbar qdd_d of the reference's output
   accelerations. Motor torque ``u = tau / gear`` clipped to the motor limits; the stance
   foot motor is passive (thesis: "the assumed torque on the stance foot is zero") or, with
   ``stance_foot_ff``, gets the primitive's stance-ankle torque (the TO's stance foot is
   flat and torqued).
5. **Spring compensation** (``springs``): the TO leg is rigid at rest, the real leg is the
   motor angles plus the spring deflection. ``"measured"`` compares y_d with the outputs of
   the real (deflected) legs, i.e. adds the measured deflection to the motor-side reference;
   ``"none"`` compares them on the motor side (springs relaxed, as the walking controller's
   ``rigid_outputs``), so the loaded stance leg sags by the deflection. The D term reads the
   leg rates on the motor side either way (spring oscillations kept out of it).

Pure JAX; the reference is a NamedTuple of arrays (vmappable: one per robot).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from bttamp.control._indices import CassieIndices, cassie_indices
from bttamp.control._kinematics import cassie_kinematics
from bttamp.control._outputs import controlled_actuators, virtual_outputs
from bttamp.control._reduced import (
    dof_partition,
    loop_jacobian,
    reduced_model,
    spring_release,
)
from bttamp.control._walking import _TORSO_SLOTS as _TORSO
from bttamp.control._walking import _wrap, foot_in_contact, output_errors

__all__ = [
    "PrimitiveConfig",
    "PrimitiveReference",
    "PrimitiveState",
    "PrimitiveController",
    "primitive_outputs",
    "outputs_of_data",
    "reference_at",
    "reference_at_com",
    "com_clock",
    "swing_direct",
    "make_primitive_controller",
]

_YAW = (1, 5)  # hip-yaw slots (angles, wrapped)


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """Primitive-tracking controller parameters (SI units; gains in eq. 3.8 order, on the 9
    controlled joints: stance hip roll, yaw, pitch, knee, swing hip roll, yaw, pitch, knee,
    foot; N m/rad and N m s/rad). Defaults: the measured best on the 28-primitive sample
    (session 5) and, for ``swing_path``, on a stratified 60 of the session-5 library and the
    whole library (session 6; ``bttamp.trajopt._tracking`` docstring)."""

    # WalkingConfig's gains but the swing foot pitch's (80, 1.6): the walking controller holds
    # that output at 0, a primitive swings it by 0.4 rad; at 80 the foot overshot by 0.1-0.2
    # rad, the heel touched down 25 ms early (median), 5 / 28 placements > 5 cm off.
    kp: tuple[float, ...] = (1400.0, 300.0, 700.0, 1500.0, 2600.0, 320.0, 2200.0, 1200.0, 400.0)
    kd: tuple[float, ...] = (90.0, 25.0, 45.0, 100.0, 80.0, 10.0, 70.0, 40.0, 8.0)
    feedforward: Literal["gravity", "primitive", "none"] = "gravity"
    accel_feedforward: float = 1.0  # scale of Mbar qdd_d (reference output accelerations)
    stance_foot_ff: bool = False  # the stance foot motor gets the primitive's u_TO (any ff)
    springs: Literal["measured", "none"] = "measured"
    # the reference's clock: "time" (t since the domain began) or "com" (the phase variable
    # of FROST-style gaits, gamma_d(tau): the time at which the primitive's CoM was as far
    # past the stance foot as the robot's is now, its rate scaled by vx / vx_primitive)
    clock: Literal["time", "com"] = "time"
    # Not in the primitive: the swing (trailing) leg's desired length is shortened by up to
    # liftoff m early in domain 1 (a sin^2 bump over the first liftoff_phase of T_1). The TO
    # lifts the trailing foot at the touch-down; the robot's loaded springs keep it on the
    # ground, pushing forward (measured, C plant: 100-180 N for ~30 ms, then scuffing).
    liftoff: float = 0.05
    liftoff_phase: float = 0.4
    # Not in the thesis (its stance foot is passive): CoM-velocity feedback through the stance
    # ankle, tau_foot = ankle_gain (vx - vx_primitive(t)) about the foot joint's axis signed so
    # that a positive gain brakes a CoM that is too fast (CoP toward the toe), N m per m/s,
    # clipped to +-ankle_limit N m (the capsule foot's line contact holds ~ m g 0.08 m).
    ankle_gain: float = 300.0
    ankle_limit: float = 35.0
    # ... plus ankle_pos_gain (N m per m) times the CoM position error past the stance foot
    # (x - x_primitive(t), world x), same sign and clip
    ankle_pos_gain: float = 0.0
    # the swing leg's desired outputs (slots 4-8): "primitive" (every stage point) or "direct"
    # (one Hermite segment per domain from its first knot to its last, ``swing_direct``: the
    # primitive's apex and landing states with their rates, not its path between them). Half
    # of the session-5 library's feasible-stop primitives swing the foot 0.3-0.77 m high
    # mid-step (stage points; median 0.29 m from a 0.13 m apex); tracking that kick slid the
    # stance foot up to 10 cm and put 157 of the 201 landings > 5 cm off. "direct" (session 6,
    # C plant, whole library): 163 of 592 tracked against 139, 15 falls against 45
    # (``bttamp.trajopt._tracking`` docstring). The direct path is not re-checked for
    # self-collision (eq. 3.6-3.7); the plant's leg geoms collide, so a shortcut through the
    # stance leg acts as a trip there (leg-leg contacts not counted yet).
    swing_path: Literal["primitive", "direct"] = "direct"
    swing_start_rate: float = 1.0  # "direct": scale of the first knot's swing-output rates
    # "direct": extra swing-leg shortening mid-swing in domain 0 (sin^2 bump, m)
    swing_clearance: float = 0.0
    # Not in the primitive: the swing foot's landing point moved by place_gain (s, x and y)
    # times the CoM velocity error (robot - primitive, world x / y) during domain 0 (a
    # capture-point-like correction, ramped in by a smoothstep of the swing phase, applied
    # to the swing leg's pitch / roll angles as shift / leg length); needs the reference's vy
    place_gain: tuple[float, float] = (0.0, 0.0)
    place_start: float = 0.0  # fraction of T_0 at which the correction's ramp starts
    touchdown_phase: float = 0.55  # earliest fraction of T_0 at which contact switches domain
    max_phase: float = 1.25  # domain 0 ends here (fraction of T_0) even without contact
    contact_height: float = 0.004  # lowest foot-capsule point below this is contact, m
    ik_damping: float = 1e-6  # Tikhonov term of the output-to-joint map

    def __post_init__(self):
        for key in ("kp", "kd"):
            if len(getattr(self, key)) != 9:
                raise ValueError(f"PrimitiveConfig.{key} needs 9 gains (eq. 3.8 order)")
        if self.feedforward not in ("gravity", "primitive", "none"):
            raise ValueError(f"PrimitiveConfig.feedforward: expected 'gravity', 'primitive' or "
                             f"'none', got {self.feedforward!r}")  # fmt: skip
        if self.springs not in ("measured", "none"):
            raise ValueError(f"PrimitiveConfig.springs: expected 'measured' or 'none', got "
                             f"{self.springs!r}")  # fmt: skip
        if self.swing_path not in ("primitive", "direct"):
            raise ValueError(f"PrimitiveConfig.swing_path: expected 'primitive' or 'direct', got "
                             f"{self.swing_path!r}")  # fmt: skip
        if self.clock not in ("time", "com"):
            raise ValueError(f"PrimitiveConfig.clock: expected 'time' or 'com', got {self.clock!r}")
        if not 0.0 <= self.place_start < 1.0:
            raise ValueError("PrimitiveConfig.place_start: need 0 <= place_start < 1")
        if not 0.0 < self.touchdown_phase <= self.max_phase:
            raise ValueError("PrimitiveConfig: need 0 < touchdown_phase <= max_phase")


class PrimitiveReference(NamedTuple):
    """One primitive as desired outputs on its stage points (leading axis 2: domain)."""

    t: jax.Array  # (2, P) stage-point times from each domain's start, s (increasing)
    y: jax.Array  # (2, P, 9) outputs of eq. 3.8 at the stage points (rad or m)
    dy: jax.Array  # (2, P, 9) their rates J qvel (rad/s or m/s)
    u: jax.Array  # (2, P, nu) the primitive's joint torques, N m (actuator order)
    stance: jax.Array  # () int32, stance leg of domain 0 (0 left, 1 right)
    x: jax.Array  # (2, P) CoM minus stance-foot centre along world x (the phase variable), m
    vx: jax.Array  # (2, P) CoM velocity along world x, m/s
    vy: jax.Array | None = None  # (2, P) CoM velocity along world y, m/s (``place_gain``)


class PrimitiveState(NamedTuple):
    """Controller state carried across ticks."""

    time: jax.Array  # () s since the start
    domain: jax.Array  # () int32, 0 before the touch-down, 1 after
    t_dom: jax.Array  # () s since the current domain began
    stance: jax.Array  # () int32, current stance leg
    step_count: jax.Array  # () int32, touch-downs so far
    td_pos: jax.Array  # (3,) swing-foot capsule centre at the touch-down, m
    sat_count: jax.Array  # (nu,) int32 ticks each motor spent saturated
    torque: jax.Array  # (nu,) last motor command (motor side), N m
    outputs: jax.Array  # (9,) outputs at the last tick
    outputs_des: jax.Array  # (9,) their desired values


class PrimitiveController(NamedTuple):
    """``init(ref) -> state``; ``step(state, data, ref) -> (ctrl (nu,), state)``."""

    init: Callable[[PrimitiveReference], PrimitiveState]
    step: Callable[[PrimitiveState, mjx.Data, PrimitiveReference], tuple[jax.Array, PrimitiveState]]
    indices: CassieIndices


def primitive_outputs(
    idx: CassieIndices, mx: mjx.Model, data: mjx.Data, qpos: jax.Array, qvel: jax.Array,
    stance: jax.Array,
) -> tuple[jax.Array, jax.Array]:  # fmt: skip
    """(y (9,), dy (9,), x, vx, vy) of eq. 3.8 (heading 0) at a full-model state, the stance
    leg given; x, vx: the CoM's position past the stance-foot centre and velocity along world
    x; vy: its velocity along world y.

    Args:
      idx: index tables; mx: the MJX model; data: any ``mjx.Data`` of it (a template).
      qpos: (nq,) and qvel: (nv,) a primitive's stage point on the full model.
      stance: 0 / 1, the domain's stance leg.

    Returns the outputs and their rates ``J qvel`` (the definition of the knots), m, m/s.
    """
    d = data.replace(qpos=qpos, qvel=qvel)
    return outputs_of_data(idx, mjx.com_vel(mx, mjx.com_pos(mx, mjx.kinematics(mx, d))), stance)


def outputs_of_data(idx: CassieIndices, d: mjx.Data, stance: jax.Array):
    """:func:`primitive_outputs` of an ``mjx.Data`` whose kinematics are already computed
    (e.g. ``mjx.put_data`` of a C ``mj_forward``)."""
    kin = cassie_kinematics(idx, d)
    out = virtual_outputs(idx, kin, d.qpos, stance, jnp.zeros(()))
    x = kin.com[0] - kin.foot_pos[stance, 0]
    return out.y, out.jac @ d.qvel, x, kin.com_vel[0], kin.com_vel[1]


def reference_at(ref: PrimitiveReference, domain: jax.Array, t: jax.Array):
    """Desired outputs of domain ``domain`` at its time ``t`` (module docstring, step 2).

    Returns (y_d (9,), dy_d (9,) per s, ddy_d (9,) per s^2, u_ff (nu,) N m). The Hermite
    curve passes through every knot with its rate; beyond [0, T] the end knot is held.
    """
    tk, yk, dk, uk = ref.t[domain], ref.y[domain], ref.dy[domain], ref.u[domain]
    y, dy, ddy, i, s = _hermite(tk, yk, dk, t)
    u = uk[i] + s * (uk[i + 1] - uk[i])
    return y, dy, ddy, u


def _hermite(tk, yk, dk, t):
    """Cubic Hermite curve through knots (tk (P,), yk (P, n), dk (P, n)) at t, end knots held
    at zero rate outside [tk[0], tk[-1]]; returns (y, dy, ddy, interval i, local s)."""
    inside = (t >= tk[0]) & (t <= tk[-1])
    tc = jnp.clip(t, tk[0], tk[-1])
    i = jnp.clip(jnp.searchsorted(tk, tc, side="right") - 1, 0, tk.shape[0] - 2)
    h = tk[i + 1] - tk[i]
    s = (tc - tk[i]) / h
    y0, y1, d0, d1 = yk[i], yk[i + 1], dk[i] * h, dk[i + 1] * h
    y1 = y0 + _wrap_yaw(y1 - y0) if yk.shape[-1] == 9 else y1
    h00, h10, h01, h11 = (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )
    y = h00 * y0 + h10 * d0 + h01 * y1 + h11 * d1
    g00, g10, g01, g11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    dy = (g00 * y0 + g10 * d0 + g01 * y1 + g11 * d1) / h
    a00, a10, a01, a11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    ddy = (a00 * y0 + a10 * d0 + a01 * y1 + a11 * d1) / h**2
    return y, jnp.where(inside, dy, 0.0), jnp.where(inside, ddy, 0.0), i, s


def swing_direct(ref: PrimitiveReference, domain: jax.Array, t: jax.Array, start_rate: float):
    """The swing-leg outputs (slots 4-8 of eq. 3.8) of ``PrimitiveConfig.swing_path =
    "direct"``: one cubic Hermite segment from the domain's first knot to its last (the
    primitive's own end values and end rates; the first knot's rate scaled by
    ``start_rate`` in domain 0), skipping the stage points between them. Returns (y, dy,
    ddy), each (5,)."""
    tk, yk, dk = ref.t[domain], ref.y[domain][:, 4:], ref.dy[domain][:, 4:]
    ends = jnp.array([0, tk.shape[0] - 1])
    scale = jnp.where(domain == 0, start_rate, 1.0)
    d = dk[ends] * jnp.stack([scale, jnp.ones(())])[:, None]
    y0, y1 = yk[0], yk[-1]
    y1 = y0 + (y1 - y0).at[1].set(_wrap((y1 - y0)[1]))  # slot 5: swing hip yaw
    y, dy, ddy, _, _ = _hermite(tk[ends], jnp.stack([y0, y1]), d, t)
    return y, dy, ddy


def com_clock(ref: PrimitiveReference, domain: jax.Array, x: jax.Array, vx: jax.Array):
    """(t, rate) of the CoM clock: the domain time at which the primitive's CoM was ``x`` m
    past the stance foot (linear in the knots, made monotone by a running max; clipped to
    the domain), and dt/d(time) = vx / vx_primitive(t) (clipped to [0, 3])."""
    xk, tk = jax.lax.cummax(ref.x[domain]), ref.t[domain]
    xk = xk + 1e-6 * jnp.arange(xk.shape[0])  # strictly increasing for the interpolation
    t = jnp.interp(x, xk, tk)
    v_ref = jnp.interp(t, tk, ref.vx[domain])
    return t, jnp.clip(vx / jnp.maximum(v_ref, 0.05), 0.0, 3.0)


def reference_at_com(ref: PrimitiveReference, domain: jax.Array, kin, stance: jax.Array):
    """``reference_at`` on the CoM clock (``PrimitiveConfig.clock = "com"``): y_d at the
    clock's time, dy_d scaled by the clock rate (chain rule; ddy_d without the rate's own
    derivative)."""
    t, rate = com_clock(ref, domain, kin.com[0] - kin.foot_pos[stance, 0], kin.com_vel[0])
    y, dy, ddy, u = reference_at(ref, domain, t)
    return y, dy * rate, ddy * rate**2, u


def _wrap_yaw(dy):
    return dy.at[jnp.array(_YAW)].set(_wrap(dy[jnp.array(_YAW)]))


def make_primitive_controller(
    model: mujoco.MjModel, mx: mjx.Model, config: PrimitiveConfig, dt: float
) -> PrimitiveController:
    """Builds the primitive-tracking controller closed over the MJX model.

    Args:
      model: the C model (index tables are read from it on the host).
      mx: ``mjx.put_model(model)``.
      config: controller parameters.
      dt: control period, s.

    ``step`` needs an ``mjx.Data`` with positions, ``cdof``, ``cinert``, ``cvel``,
    ``subtree_com`` and (for the gravity feed-forward or ``accel_feedforward``) ``qM``
    (``mjx.forward``, every ``mjx.step``, or kinematics + com_pos + crb + com_vel).
    """
    cfg = config
    idx = cassie_indices(model)
    perms = jnp.asarray(dof_partition(idx))
    kp, kd = jnp.asarray(cfg.kp), jnp.asarray(cfg.kd)
    gear = jnp.asarray(idx.gear)
    lo, hi = jnp.asarray(idx.ctrl_range[:, 0]), jnp.asarray(idx.ctrl_range[:, 1])
    body_mass = jnp.asarray(model.body_mass)
    foot_act = jnp.asarray(idx.motor_act[:, 4])
    foot_jnt = jnp.asarray(model.dof_jntid[idx.motor_dof[:, 4]])
    need_red = cfg.feedforward == "gravity" or cfg.accel_feedforward != 0.0

    def init(ref: PrimitiveReference) -> PrimitiveState:
        z = jnp.zeros(())
        return PrimitiveState(
            time=z, domain=jnp.zeros((), jnp.int32), t_dom=z,
            stance=jnp.asarray(ref.stance, jnp.int32), step_count=jnp.zeros((), jnp.int32),
            td_pos=jnp.full(3, jnp.nan), sat_count=jnp.zeros(model.nu, jnp.int32),
            torque=jnp.zeros(model.nu), outputs=jnp.zeros(9), outputs_des=jnp.zeros(9),
        )  # fmt: skip

    def switch(state, kin, ref):
        """Domain 0 -> 1 at the actual touch-down (module docstring, step 3)."""
        contact = foot_in_contact(idx, kin, cfg.contact_height)
        sw = 1 - state.stance
        s = state.t_dom / ref.t[0, -1]
        done = (state.domain == 0) & (((s >= cfg.touchdown_phase) & contact[sw]) |
                                      (s >= cfg.max_phase))  # fmt: skip
        return state._replace(
            domain=jnp.where(done, 1, state.domain),
            t_dom=jnp.where(done, 0.0, state.t_dom),
            stance=jnp.where(done, sw, state.stance),
            step_count=state.step_count + done,
            td_pos=jnp.where(done, kin.foot_pos[sw], state.td_pos),
        )

    def step(state: PrimitiveState, data: mjx.Data, ref: PrimitiveReference):
        kin = cassie_kinematics(idx, data)
        state = switch(state, kin, ref)
        st = state.stance
        perm = perms[st]
        if cfg.clock == "com":  # phase variable: CoM past the stance foot, world x
            t_ref, _ = com_clock(ref, state.domain, kin.com[0] - kin.foot_pos[st, 0],
                                 kin.com_vel[0])  # fmt: skip
            y_d, dy_d, ddy_d, u_ff = reference_at_com(ref, state.domain, kin, st)
        else:
            t_ref = state.t_dom
            y_d, dy_d, ddy_d, u_ff = reference_at(ref, state.domain, state.t_dom)
        if cfg.swing_path == "direct":  # the swing leg skips the primitive's path
            ys, dys, ddys = swing_direct(ref, state.domain, t_ref, cfg.swing_start_rate)
            y_d, dy_d, ddy_d = y_d.at[4:].set(ys), dy_d.at[4:].set(dys), ddy_d.at[4:].set(ddys)
            if cfg.swing_clearance:
                T0 = ref.t[0, -1]
                w0 = jnp.pi / T0
                ph0 = jnp.clip(state.t_dom * w0, 0.0, jnp.pi) * (state.domain == 0)
                y_d = y_d.at[7].add(-cfg.swing_clearance * jnp.sin(ph0) ** 2)
                dy_d = dy_d.at[7].add(-cfg.swing_clearance * w0 * jnp.sin(2 * ph0) * (ph0 < jnp.pi))
        if any(cfg.place_gain):  # footstep correction on the CoM velocity error, domain 0
            dom = state.domain
            v_ref = jnp.stack([jnp.interp(t_ref, ref.t[dom], ref.vx[dom]),
                               jnp.interp(t_ref, ref.t[dom], ref.vy[dom])])  # fmt: skip
            sp = jnp.clip((state.t_dom / ref.t[0, -1] - cfg.place_start) /
                          (1.0 - cfg.place_start), 0.0, 1.0)  # fmt: skip
            ramp = sp * sp * (3.0 - 2.0 * sp) * (dom == 0)
            shift = jnp.asarray(cfg.place_gain) * (kin.com_vel[:2] - v_ref) * ramp
            y_d = y_d.at[6].add(shift[0] / y_d[7]).at[4].add(shift[1] / y_d[7])
        if cfg.liftoff:  # trailing-leg lift-off bump, domain 1 only (slot 7: swing leg length)
            T1 = ref.t[1, -1] * cfg.liftoff_phase
            w = jnp.pi / T1
            ph = jnp.clip(state.t_dom * w, 0.0, jnp.pi) * (state.domain == 1)
            bump = cfg.liftoff * jnp.sin(ph) ** 2
            dbump = cfg.liftoff * w * jnp.sin(2 * ph) * (ph < jnp.pi) * (ph > 0)
            y_d, dy_d = y_d.at[7].add(-bump), dy_d.at[7].add(-dbump)
        out = virtual_outputs(idx, kin, data.qpos, st, jnp.zeros(()))
        y = out.y
        if cfg.springs == "none":  # motor side: springs relaxed (the TO's rigid leg, sagging)
            dq = spring_release(idx, data, loop_jacobian(idx, data))
            y = y + jnp.where(_TORSO, 0.0, out.jac @ dq)
        e, de, _, _, _, solve = output_errors(
            idx, kin, data, y, out.jac, y_d, dy_d, st, perm, cfg.ik_damping
        )  # eq. 3.9
        tau = -kp * solve(e) - kd * solve(de)  # eq. 3.10 in joint space
        acts = controlled_actuators(idx, st)
        if need_red:
            red = reduced_model(idx, kin, data, mjx.full_m(mx, data), st, perm, body_mass,
                                flat=True, ankle_locked=True)  # fmt: skip
            if cfg.feedforward == "gravity":
                tau = tau + red.gbar_static
            if cfg.accel_feedforward != 0.0:
                tau = tau + cfg.accel_feedforward * (red.mbar @ solve(ddy_d))
        if cfg.feedforward == "primitive":
            tau = tau + u_ff[acts]
        raw = jnp.zeros(model.nu).at[acts].set(tau / gear[acts])
        a_st = foot_act[st]
        if cfg.stance_foot_ff:  # the primitive's stance-ankle torque (the TO foot is flat)
            raw = raw.at[a_st].set(u_ff[a_st] / gear[a_st])
        if cfg.ankle_gain:  # CoM-velocity feedback through the stance ankle (not in the thesis)
            vx_ref = jnp.interp(t_ref, ref.t[state.domain], ref.vx[state.domain])
            sign = jnp.sign(data.xaxis[foot_jnt[st], 1])  # + about +y: toe down, CoP forward
            fb = cfg.ankle_gain * (kin.com_vel[0] - vx_ref)
            if cfg.ankle_pos_gain:
                x_ref = jnp.interp(t_ref, ref.t[state.domain], ref.x[state.domain])
                fb = fb + cfg.ankle_pos_gain * (kin.com[0] - kin.foot_pos[st, 0] - x_ref)
            tau_a = jnp.clip(fb * sign, -cfg.ankle_limit, cfg.ankle_limit)
            raw = raw.at[a_st].add(tau_a / gear[a_st])
        ctrl = jnp.clip(raw, lo, hi)
        new = state._replace(
            time=state.time + dt, t_dom=state.t_dom + dt,
            sat_count=state.sat_count + ((raw < lo) | (raw > hi)), torque=ctrl,
            outputs=y, outputs_des=y_d,
        )  # fmt: skip
        return ctrl, new

    return PrimitiveController(init=init, step=step, indices=idx)
