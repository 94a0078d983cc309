"""Cassie walking controllers: {PD, passivity} x {ALIP, heuristic} footsteps.

One tick: stance switching on contact, footstep target (ALIP eq. 4.2-4.6 or heuristic),
swing Bezier, virtual-constraint outputs (Table 3.1, eq. 3.8), their errors (eq. 3.9)
mapped to joint errors through the stance-constrained output Jacobian (the "inverse
kinematics back to the joint frames" of §3.4.1), then either

* ``pd``: ``tau = -K_P e - K_D de + Gbar_static`` (eq. 3.10 with static gravity
  compensation through the reduced model), or
* ``passivity``: ``tau = Mbar qdd_r + Gbar - K_P e - (Cbar + K_D) de`` (eq. 4.17 in joint
  torques, so ``Bbar = I``; ``Cbar = 1/2 d Mbar/dt`` by ``jax.jvp``, see ``_passivity``),

motor torque ``u = tau / gear`` clipped to the motor limits (saturation counted).
The stance foot motor gets zero torque.

The ALIP footstep uses eq. 4.8 (vertical CoM velocity, ``alip_vz``); the swing curves run
slower than the step phase (``swing_phase_scale``) so that touch-down comes at the planned T.

Not in the thesis: the footstep planners see ``command + v_int``, where ``v_int`` integrates
the heading-frame CoM speed error (``speed_integral_gain``, clipped to
``speed_integral_limit``), so the mean speed meets the command despite what the ALIP
prediction does not model (session 3, MJX: it settles at 0.1-0.15 m/s at 1.5 m/s, about 0
at 0.5 m/s; session 2, with touch-downs at 0.83 T, it sat at its 0.3 m/s clip from 1 m/s).
Also not in the thesis: the step period shortens with the commanded speed
(``step_period_slope``). Optional and off by default: a PD feedforward ``Mbar qdd_r``
(``pd_feedforward``; at 1 it fell at 1.5 m/s and tripled the peak-to-valley at 1.25 m/s).
Also not in the thesis: step-timing adaptation (``step_timing``): a step whose ALIP footstep
leaves the swing leg's lateral range (a push toward the stance foot asks for a crossing step)
ends sooner, at the latest touch-down whose footstep is in range
(:func:`bttamp.control._footstep.alip_step_time`), so the other leg takes the wide step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from bttamp.control._footstep import (
    alip_first_step_time,
    alip_footstep,
    alip_footstep_curve,
    alip_step_time,
    heuristic_footstep,
)
from bttamp.control._indices import CassieIndices, cassie_indices
from bttamp.control._kinematics import CassieKinematics, cassie_kinematics
from bttamp.control._outputs import (
    controlled_actuators,
    foot_pitch_torque,
    leg_polar,
    stance_leg_target,
    virtual_outputs,
    yaw_rotation,
)
from bttamp.control._passivity import (
    measured_base_output_rates,
    passivity_torque,
    qpos_rate_fn,
    reduced_model_rate,
)
from bttamp.control._reduced import (
    constraint_map,
    dof_partition,
    loop_jacobian,
    reduced_model,
    spring_release,
)
from bttamp.control._swing import swing_reference


@dataclasses.dataclass(frozen=True)
class WalkingConfig:
    """Walking controller parameters (SI units; gains in joint space, eq. 3.8 order).

    Gains act on the 9 controlled joints: stance hip roll, yaw, pitch, knee, swing hip
    roll, yaw, pitch, knee, foot (N m/rad and N m s/rad).
    """

    law: Literal["pd", "passivity"] = "pd"
    footstep: Literal["alip", "heuristic"] = "alip"
    step_period: float = 0.42  # T at zero commanded speed, s
    # Not in the thesis: T = step_period + step_period_slope |v_x command| (clipped to
    # [0.25, 0.5] s), the duration of each new step and the ALIP's T for the next one:
    # 0.40 / 0.39 s at 0.4 / 0.6 m/s, 0.345 s at 1.5 m/s. Session 3, MJX: T = 0.35 s gave a
    # peak-to-valley CoM velocity of 0.057-0.060 m/s at 0.5 m/s, T = 0.4 s 0.074 / 0.084 at
    # 0.4 / 0.6 m/s (thesis 0.07-0.1), T = 0.45 s 0.090 / 0.112; 1.5 m/s walked at 0.35 s.
    step_period_slope: float = -0.05  # s per m/s
    # W, lateral foot distance, m. 0.26 m fell at 1.5 m/s in MJX (session 3: the lateral
    # orbit widened to 0.37 m within 9 s); 0.2 m walked 20 s there, 0.19 m measured.
    step_width: float = 0.2
    first_step_fraction: float = 0.5  # the first step (from standing) lasts this many T
    # Not in the thesis: the first step lasts _footstep.alip_first_step_time of the lateral
    # CoM offset from the stance foot at init (the step that leaves the orbit's lateral
    # momentum, eq. 4.2 / 4.6), clipped to [0.1 s, first_step_fraction T]. Session 6, C plant,
    # PD 1.0 m/s, 0.01 rad noise, 1 m/s^2 ramp: the 0.5 T first step left 0.31 m/s lateral
    # velocity (orbit: 0.2 m/s), the second footstep sat at the min_width clip (a crossing
    # step asked for) and with the lateral speed integral on the gait then weaved (step-mean
    # v_y +-0.4-0.6 m/s); first_step_fraction 0.3 (~ this time) did not weave (<= 0.02 m/s).
    # With it on and the lateral integral ON (0.5 1/s): C plant, PD 0 / 0.5 / 1.0 / 1.5 m/s x 8
    # seeds x 20 s, 32 / 32 walked, step-mean |v_y| <= 0.034 m/s, speed error +0.0002 / +0.005
    # / +0.011 / +0.008 m/s, footsteps median 0.38 / 0.74 / 1.11 / 2.14 cm, max 0.43 / 0.78 /
    # 1.24 / 2.34 (results/walk_start/s6_cplant_pd_20s_firstalip_latint05.json, 219 CPU s): a
    # start-up fix on its own. Off: the lateral integral is off instead (its default), and this
    # is not measured in MJX, with that default, or for the passivity law.
    first_step_alip: bool = False
    com_height: float = 0.85  # ALIP h, m
    hip_height: float = 0.87  # stance hip point above the stance foot point, m
    freeze_phase: float = 0.85  # the footstep target is held from this phase on
    torso_pitch: float = 0.0  # desired pelvis pitch, rad (+ nose down)
    swing_clearance: float = 0.09  # swing apex height, m
    touchdown_depth: float = 0.0  # swing curve ends this far below the ground, m
    touchdown_phase: float = 0.55  # earliest phase at which contact ends the step
    # The swing curves run at this times the step phase, so that the foot reaches the ground
    # at s ~ 1 (contact within contact_height at curve phase ~0.92). At 1.0 with
    # touchdown_depth 0.02 the steps ended at 0.83 T (session 2): the ALIP footstep assumed
    # T and placed the foot too far ahead, speed error -0.085 / -0.18 at 1.0 / 1.25 m/s.
    # Session 3, MJX: 0.92 with depth 0 ends the steps at 0.342-0.345 s (T = 0.35).
    swing_phase_scale: float = 0.92
    max_phase: float = 1.25  # the step ends here even without contact
    contact_height: float = 0.004  # lowest capsule point below this is contact, m
    heuristic_gain: float = 0.15  # velocity feedback of the heuristic footstep, s
    max_step: float = 0.65  # max sagittal footstep offset from the stance foot, m
    min_width: float = 0.06  # min lateral footstep offset from the stance foot, m
    max_width: float = 0.55  # max lateral footstep offset from the stance foot, m
    # Step-timing adaptation (not in the thesis; ALIP footsteps only; Khadiv et al. 2020 and
    # Gibson et al. 2022, see _footstep.alip_step_time): while the ALIP footstep of the current
    # step, predicted for the planned touch-down, lies outside the swing leg's lateral range
    # (min_width .. max_width from the stance foot, the footstep clip; a crossing step after a
    # push toward the stance foot) by more than step_timing_tol, the step is shortened to the
    # latest touch-down whose footstep is in range (at least step_timing_min_left s from now):
    # the phase s keeps its value and runs faster (duration and t_step rescaled), so the swing
    # curve is re-timed from "now", not jumped. Off by default: unpushed PD walking on the C
    # plant (session 5) never fired it in 10 s at 0.4 / 0.5 / 0.6 m/s or 60 s at 0.5 / 1.5 m/s
    # (2 s ramps; with it off the 10 s walks have the same metrics to 4 digits), but with the
    # push sweeps' 1 s ramp to 1.0 m/s it fired 1-11 ticks before the push (the first
    # 1.9-2.5 s) in 30 / 32 trials (2 / 32 at 0 m/s), so unpushed walking is not always
    # unchanged. 0.3 m/s lateral pushes at a random phase and side, 0.5 m/s: 64 / 64 up with
    # it, 41 / 64 without (configs/push_walking_cplant.yaml; the push configs turn it on).
    step_timing: bool = False
    step_timing_min_left: float = 0.12  # s, shortest time left to touch-down it may choose
    step_timing_tol: float = 0.01  # m, lateral range violation that triggers it
    # Stance gains place each joint near 4 Hz with damping ratio ~0.8 on the diagonal of the
    # reduced inertia Mbar at the home pose (Kp = I w^2, Kd = 2 zeta I w); swing gains are
    # 4x Kp, 2x Kd of that (about 8 Hz): at 4 Hz the swing foot landed 4 cm short of its
    # target at 0.5 m/s and 11 cm at 1 m/s (MJX, session 2), at 8 Hz 2 and 4 cm.
    kp: tuple[float, ...] = (1400.0, 300.0, 700.0, 1500.0, 2600.0, 320.0, 2200.0, 1200.0, 80.0)
    kd: tuple[float, ...] = (90.0, 25.0, 45.0, 100.0, 80.0, 10.0, 70.0, 40.0, 1.6)
    alip_mean_speed: bool = True  # ALIP targets the step-average speed (else end-of-step)
    # Weight of the CoM vertical velocity in the eq. 4.7-4.8 footstep (0: eq. 4.3/4.5; 1: eq.
    # 4.8 with the current v_z standing in for v_z(T_k^-)).
    # Session 3, MJX, 1.5 m/s: with 1 the speed integral settled at 0.14 m/s, with 0 at 0.25.
    alip_vz: float = 1.0
    speed_integral_gain: float = 0.5  # 1/s, integral of the heading-frame CoM speed error
    speed_integral_limit: float = 0.5  # m/s, clip of that integral (added to the command)
    # Gain of the lateral (heading-frame y) part of that integral, 1/s; None: the same gain.
    # After a lateral push the y error integrates to a lateral velocity bias the footsteps
    # then follow (the robot drifts back against the push for seconds). Session 6: 0 (was
    # None, 0.5 1/s) for the PD law's sake (the passivity law keeps None in LAW_DEFAULTS).
    # The y integral is a lateral *position* feedback, v_int_y = -k (y_com - y_com(0)),
    # closed around the ALIP lateral velocity response, which lags about two steps and
    # overshoots (3-4x: v_int_y of +-0.15 m/s drove step-mean v_y of +-0.6 m/s). With PD
    # (T = 0.37 s at 1 m/s) that loop weaves, period ~10 steps (3.7 s), +-0.3 m, seeded by the
    # start (the first step from the 0.28 m home stance leaves 0.36 m/s lateral velocity
    # against the orbit's 0.2 m/s, the second footstep is clipped at min_width and the
    # integral winds to -0.12 m/s by 1.4 s); the weave's crossing-step demand (min_width clip)
    # is where the MJX sweep's PD 1.0 m/s start (seed 1, 0.01 rad noise, 1 m/s^2 ramp) fell at
    # 4.5 s (footstep 29 cm off). C plant, PD 1.0 m/s, seeds 0/1, 10 s: step-mean |v_y| max
    # 0.40 / 0.45 m/s and footsteps 1.1-1.2 / 4.7-5.3 cm median / max with 0.5; 0.00 m/s and
    # 1.1 / 1.2 cm with 0 (mean speed 1.033 / 1.030 against 1.031 / 1.029); with no integral
    # at all (speed_integral_gain 0) 1.121 m/s: the sagittal part is needed. With 0, C plant,
    # 0 / 0.5 / 1.0 / 1.5 m/s x 8 seeds (0.01 rad noise, 1 m/s^2 ramp), 20 s: 32 / 32 walked,
    # speed error after 3 s +0.0004..+0.0007 / +0.007..+0.008 / +0.012..+0.013 / +0.010 m/s,
    # footsteps median 0.39 / 0.74 / 1.12 / 2.15 cm (max 0.40 / 0.81 / 1.26 / 2.42), peak-to-
    # valley 0.056 / 0.082 / 0.097 / 0.139 m/s, step-mean |v_y| <= 0.012 m/s (no drift);
    # results/walk_start/s6_cplant_pd_20s.json, 255 CPU s. MJX (walk_sweep run=s6_cpu_20s, 2
    # seeds, 20 s): PD 0-1.5 m/s 8 / 8 walked, speed error <= 0.019 m/s, footsteps <= 2.2 /
    # 2.5 cm median / max (the walk_sweep docstring's table).
    speed_integral_lateral_gain: float | None = 0.0
    # Anti-windup of that integral during a command ramp (not in the thesis): it holds while
    # the commanded velocity changes faster than this (m/s^2, either axis; None: never), so
    # the lag behind a ramp is not integrated into an overshoot after it
    # (:func:`speed_integral_update`).
    speed_integral_hold_rate: float | None = None
    ik_damping: float = 1e-6  # Tikhonov term of the output-to-joint map
    rigid_outputs: bool = True  # leg outputs on the motor side (springs relaxed)
    # Passivity qdd_r with Jdot_y qdot (output curvature). Off: measured no better (C plant,
    # T = 0.3 s, max_step 0.8 m, 1.5 m/s: fell at 6.1 s with it, 8.0 s without).
    passivity_jdot: bool = False
    # Passivity swing-output rates with the true pelvis angular velocity (IMU) instead of
    # the one the stance map infers with the stance ankle fixed: the passive stance ankle
    # turns at about v/h (1.7 rad/s at 1.5 m/s), which the fixed-ankle map reads as pelvis
    # pitch rate, biasing de of the swing leg pitch and braking the swing (see _passivity).
    passivity_base_rate: bool = True
    # Passivity law gains (eq. 4.17 k_P,pc, k_D,pc; eq. 3.8 order); None: kp / kd above.
    # Measured (C plant, T = 0.3 s, 1.5 / 2.0 m/s): stance hip-yaw kp 1200 or 2400 (from
    # 300) made the pelvis yaw swing larger (+-0.5 rad) and fell sooner; left at None.
    passivity_kp: tuple[float, ...] | None = None
    passivity_kd: tuple[float, ...] | None = None
    # Passivity: bound on the stance hip-yaw torque (joint side, N m; None: motor limit
    # only). The menagerie foot is a capsule on a condim-3 floor: two contact points, no
    # torsional friction, so the floor resists a yaw moment of at most ~mu N * 0.08 m
    # (~25 N m in single stance); the reduced model holds the foot's yaw rigidly (eq. 4.11).
    # Measured (C plant, 1.5 / 2.0 m/s): 20 N m left the +-0.3-0.4 rad pelvis yaw swing as
    # it was; not a fix on its own, left off.
    passivity_stance_yaw_limit: float | None = None
    # Passivity: D term of the stance hip-yaw output from the measured pelvis yaw rate, the
    # rate of that output's error e_1 = -(psi_pelvis - psi) (y_d of slot 1 is
    # q_yaw + psi_pelvis - psi). Off: the hip-yaw joint rate, equal to -psi_pelvis' only
    # while the stance foot holds its yaw; the capsule foot does not (it twists 0.04-0.07
    # rad per stance at 1 m/s, with condim 4 and 0.02 m torsional friction too), so the D
    # term damped the joint and left the pelvis yaw undamped. Measured (C plant, T = 0.3 s,
    # max_step 0.8, 6 s): off, 1.5 / 2.0 m/s fell at 3.7 / 2.8 s (pelvis yaw growing
    # +-0.05 -> +-0.8 rad over 6 steps); on, 1.5 m/s walked (pelvis yaw peak-to-peak
    # 0.02 rad per step, footsteps 1.7 / 1.8 cm), 2.0 m/s fell at 3.2 s.
    passivity_heading_rate: bool = True
    # Passivity: rate and acceleration of the stance leg-length target in dy_d / ddy_d
    # (_outputs.stance_leg_target; not in the thesis, whose y_d of that output has none).
    # Off: the target moves at up to 0.55 m/s at 2 m/s with a zero dy_d.
    passivity_stance_leg_ff: bool = False
    # Passivity: PD (joint side, N m/rad, N m s/rad; None: off) on the stance foot's pitch
    # (heel-to-toe axis elevation, target 0: flat, both capsule ends on the floor) through the
    # stance foot motor, which eq. 4.10-4.15 leave unactuated (free stance ankle on a line
    # contact); not in the thesis. At 2 m/s the foot rocks onto one contact in 25 % of the
    # stance, where the floor holds almost no yaw moment.
    passivity_stance_foot_kp: float | None = None
    passivity_stance_foot_kd: float = 0.0
    # Passivity: the stance leg-length error (e, de of eq. 4.17) ramps in over this phase
    # after touch-down (smoothstep; 0: off), so the landing leg, shorter than the stance
    # target at touch-down (by ~7 cm at 2 m/s), is not driven at once (knee saturation).
    passivity_stance_leg_blend: float = 0.0
    # Weight of the heading correction in the swing hip-yaw output's desired value
    # (y_d = weight * clip(psi - psi_pelvis, +-0.35 rad)); 0 holds the swing hip yaw at zero.
    # The hip-yaw motor turning the swing leg against the pelvis yaw pushes the pelvis the
    # other way (its reaction), which only the stance foot's friction can take back.
    swing_yaw_heading: float = 1.0
    pd_feedforward: float = 0.0  # PD law: scale of the Mbar qdd_r feedforward (not eq. 3.10)

    @classmethod
    def for_law(cls, law: str, **overrides) -> WalkingConfig:
        """The config of ``law`` with its per-law defaults (:data:`LAW_DEFAULTS`), then
        ``overrides``: ``WalkingConfig.for_law("passivity")`` is the tuned passivity setup."""
        if law not in LAW_DEFAULTS:
            raise ValueError(f"WalkingConfig.for_law: law must be 'pd' or 'passivity', got {law!r}")
        return cls(law=law, **{**LAW_DEFAULTS[law], **overrides})

    def __post_init__(self):
        if self.law not in ("pd", "passivity"):
            raise ValueError(f"WalkingConfig.law must be 'pd' or 'passivity', got {self.law!r}")
        if self.footstep not in ("alip", "heuristic"):
            raise ValueError(
                f"WalkingConfig.footstep must be 'alip' or 'heuristic', got {self.footstep!r}"
            )
        for key in ("kp", "kd", "passivity_kp", "passivity_kd"):
            if getattr(self, key) is not None and len(getattr(self, key)) != 9:
                raise ValueError(f"WalkingConfig.{key} needs 9 gains (eq. 3.8 order)")
        for key in ("step_period", "com_height", "hip_height"):
            value = getattr(self, key)
            if isinstance(value, (int, float)) and value <= 0:  # traced values are not checked
                raise ValueError(f"WalkingConfig.{key} must be > 0, got {value}")


# Per-law defaults applied by WalkingConfig.for_law (and so by the walking experiments) on
# top of the shared fields above, which are the PD law's tuned values.
# Passivity (session 3, MJX 60 s): T = 0.3 s at zero speed and max_step 0.8 m walked 0.5 and
# 1.0 m/s (1.0 m/s: speed error -0.0013 m/s). With the slope, T = 0.275 s at 0.5 m/s and the
# 0.25 s clip from 1 m/s on. Session 4, C plant (substeps 2, 6 s, heading-rate D term on):
# 0.5 / 1.0 m/s walked, footsteps 0.04 / 0.49 cm median; 1.5 m/s walked (6 s, substeps 1,
# 1.7 cm); 2.0 m/s still falls: W 0.2 / 0.15 / 0.12 m fell at 3.2 / 3.9 / 4.4 s, T from
# step_period 0.4 (0.3 s at 2 m/s) at 3.8 s (W 0.2); the first thing to go at 2 m/s is a
# lateral footstep error alternating in sign and doubling each step (1 -> 2 -> 6 -> 9 cm),
# the pelvis yaw grows after it. W 0.12 with a 4 s ramp (instead of 2 s) fell at 7.2 s, with
# freeze_phase 0.7 at 7.0 s; doubling the swing-roll gains did not help (4.1 s).
# Session 5, C plant, 60 s (substeps 1, 2 s ramp, after 3 s; scripts/walk_passivity_cplant.py):
# 0 / 0.5 / 1.0 / 1.5 m/s walked, speed error +0.0004 / +0.003 / +0.0035 / +0.0043 m/s,
# footsteps median 0.03 / 0.04 / 0.51 / 1.53 cm (max 0.04 / 0.06 / 0.70 / 2.03), peak-to-valley
# 0.12 / 0.097 / 0.095 / 0.12 m/s, knees saturated in 7.4 / 4.9 / 2.5 / 3.6 % of the ticks
# (after touch-down); 1.75 m/s fell at 9.4 s, 1.9 at 3.7 s, 2.0 at 3.2 s. At 2.0 m/s it is not
# the lateral loop (L_x at touch-down predicted within 3 % from mid-step) nor saturation (3x
# motor limits: fell at 3.24 s, same trajectory): the first fault is the stance foot turning
# on the floor (0.14 rad in the stance that starts at 2.0 s, <= 0.05 rad before; floor yaw
# moment up to 41 N m, 24-29 at 1.0-1.5 m/s, following the swing foot's forward acceleration),
# then the pelvis yaw (0.06 -> 0.22 -> 0.56 rad), the swing leg roll and the footstep. Tried at
# 2.0 m/s, 6 s, none walked: stance hip-yaw bound 20 / 28 N m (fell 3.6 / 3.7 s); stance
# hip-yaw row of Mbar qdd_r scaled 0 / 0.5 (3.4 / 3.1 s); stance hip-yaw kp 0 (3.7 s); swing
# foot pitch gains 3x kp, 2.5x kd (3.3 s); quintic swing blend [0,0,0,1,1,1] (30 % lower peak
# acceleration: 4.2 s; with W 0.12: 5.4 s, the feet then turning 0.5-0.9 rad per step; W 0.12
# and yaw kp 0: 4.9 s); T 0.35 s (3.2 s; quintic 4.0 s, + W 0.14 4.5 s); T 0.3 s quintic
# (4.0 s); plant with torsional friction 0.05 m (condim 4, diagnostic only): 3.4 s, the foot
# still turned 0.18 rad in that stance; speed integral off: 3.9 s; stance hip yaw passive
# (bound 0): 2.6 s (with W 0.12 and the quintic: 3.1 s). The stance foot's yaw excursion in
# mid-stance (it turns back by lift-off) grows with speed on the ramp: 0.10 / 0.17 / 0.24 /
# 0.46 rad at 0.9 / 1.45 / 1.66 / 1.86 m/s, with the capsule centre moving < 1 cm.
# Session 5, second try at 2.0 m/s (C plant, 6 s, fell at; step_timing on for the first
# three, baseline 3.42 s there; off for the rest, baseline 3.18 s): stance leg-length
# feed-forward (passivity_stance_leg_ff) 3.38 s; + stance-foot pitch PD kp 200 / kd 4
# (passivity_stance_foot_kp / _kd) 3.35 s; that PD alone 3.23 s; PD kp 600 / kd 10 alone
# 3.63 s; W 0.12 + leg feed-forward + PD kp 200 / kd 4 WALKED 6 s (mean 2.041 m/s,
# footsteps 2.4 / 2.7 cm median / max, T 0.256 s, knees saturated in 2.6 / 2.2 % of ticks).
# That set, 60 s at 2.0 m/s: WALKED (mean speed 2.005 m/s after 3 s, footsteps 2.22 / 3.60 cm
# median / max, peak-to-valley 0.141 m/s, T 0.256 s, knees saturated in 2.6 / 2.5 % of ticks;
# 263 CPU s): step_width=0.12 passivity_stance_leg_ff=true passivity_stance_foot_kp=200
# passivity_stance_foot_kd=4 (scripts/walk_passivity_cplant.py --set ...), the passivity
# default since: 0 / 0.5 / 1.0 / 1.5 m/s with it walked 60 s too (speed error +0.0004 /
# +0.0027 / +0.0040 / +0.0039 m/s, footsteps median 0.02 / 0.14 / 0.40 / 1.01 cm, max 0.04 /
# 0.14 / 0.56 / 1.36, peak-to-valley 0.129 / 0.101 / 0.106 / 0.134 m/s, left knee saturated
# in 8.7 / 6.0 / 3.3 / 5.3 % of ticks; 333 CPU s). Which of the three parts is needed is not
# measured (no ablation).
# Session 6, noisy starts (0.01 rad, CassieEnv's draw; 1 m/s^2 ramp), C plant, 8 seeds per speed,
# 10 s: 0 / 0.5 / 1.0 / 1.5 m/s 32 / 32 walked (speed error after 3 s +0.003..+0.004 / +0.013
# / +0.024..+0.026 / +0.028..+0.030 m/s, footsteps median 0.02 / 0.14 / 0.42 / 1.04 cm, max
# 0.04 / 0.14 / 0.53 / 1.32), 2.0 m/s 7 / 8 (env seed 36 fell at 4.15 s, footstep 31 cm off;
# the others +0.043 m/s, 2.3 / 3.7 cm); results/walk_start/s6_cplant_passivity_10s.json, 287 CPU
# s. MJX: 2.0 m/s fell once in each batched sweep (session 5 seed 3 at 4.19 s, session 6 seed 8
# at 4.40 s), 16 / 16 walked 6 s in a batch of seeds 0-7 (scripts/walk_passivity_mjx.py).
LAW_DEFAULTS: dict[str, dict] = {
    "pd": {},
    "passivity": {
        # The lateral speed integral at the sagittal gain, as measured (60 s walks, pushes
        # 32 / 32); its step-mean v_y stayed <= 0.01 m/s (C plant, 2.0 m/s, 4 seeds, 8 s).
        "speed_integral_lateral_gain": None,
        # Session 6: the speed integral holds during command ramps (anti-windup). C plant, 0.01
        # rad noise, 1 m/s^2 ramp, 8 seeds, 10 s: 2.0 m/s 8 / 8 walked with it, 7 / 8 without
        # (env seed 36 fell at 4.15 s, walked with it: the overshoot after the ramp, step-mean
        # v_x peak +0.27 against +0.35 m/s); speed error after 3 s +0.034 against +0.043 m/s,
        # footstep max 3.3 / 3.7 cm; 0 / 0.5 / 1.0 / 1.5 m/s 32 / 32 both ways, speed error
        # +0.004 / +0.010 / +0.018 / +0.020 against +0.004 / +0.013 / +0.025 / +0.029 m/s,
        # footsteps unchanged (results/walk_start/s6_cplant_passivity*_hold.json). MJX, 2.0 m/s,
        # seeds 0-7, 6 s: 16 / 16 both ways, +0.077 against +0.095 m/s over 3-6 s.
        "speed_integral_hold_rate": 0.1,
        "step_period": 0.3,
        "max_step": 0.8,
        "step_width": 0.12,
        "passivity_stance_leg_ff": True,
        "passivity_stance_foot_kp": 200.0,
        "passivity_stance_foot_kd": 4.0,
    },
}


class WalkCommand(NamedTuple):
    """High-level command."""

    velocity: jax.Array  # (2,) desired CoM velocity (x, y) in the heading frame, m/s
    heading: jax.Array  # () desired heading (yaw), rad


class WalkingState(NamedTuple):
    """Controller state carried across ticks."""

    time: jax.Array  # () controller time, s
    stance: jax.Array  # () int32, 0 left / 1 right
    t_step: jax.Array  # () time since the current step began, s (rescaled with the duration
    # when step_timing shortens the step: t_step / duration is the phase)
    duration: jax.Array  # () planned duration of the current step, s
    step_count: jax.Array  # () int32
    swing_start: jax.Array  # (3,) lift-off point of the swing foot, m
    target: jax.Array  # (3,) current footstep target of the swing foot, m
    td_pos: jax.Array  # (3,) foot point at the last touch-down, m
    td_target: jax.Array  # (3,) footstep target at the last touch-down, m
    sat_count: jax.Array  # (nu,) int32 ticks each motor spent saturated
    torque: jax.Array  # (nu,) last motor torque command, N m (motor side)
    outputs: jax.Array  # (9,) virtual-constraint outputs at the last tick (eq. 3.8)
    outputs_des: jax.Array  # (9,) their desired values
    v_int: jax.Array  # (2,) integral correction added to the commanded velocity, m/s
    command_prev: jax.Array  # (2,) commanded velocity at the last tick, m/s (ramp hold)


class WalkingController(NamedTuple):
    """``init(data) -> state`` and ``step(state, data, command) -> (ctrl, state)``."""

    init: Callable[[mjx.Data], WalkingState]
    step: Callable[[WalkingState, mjx.Data, WalkCommand], tuple[jax.Array, WalkingState]]
    indices: CassieIndices


_TORSO_SLOTS = jnp.array([True, False, True, False, False, False, False, False, False])
_STANCE_LEG_SLOT = jnp.arange(9) == 3


def _wrap(a):
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def output_errors(idx, kin, data, y, jac, y_d, dy_d, stance, perm, ik_damping):
    """Eq. 3.9 errors of the Table 3.1 outputs and their map to the controlled joints.

    Output rates: the torso and the stance leg length from the full ``J qvel`` (pelvis rate,
    IMU), the other legs from the motor velocities through the rigid stance-manifold map
    (spring oscillations kept out of the D term). Hip-yaw errors are wrapped to (-pi, pi].

    Returns:
      (e (9,), de (9,), jy (9, 9) output Jacobian on the stance manifold, tmap (the
      ``constraint_map``), rate_full (9,) ``J qvel``, solve: v -> damped ``jy`` least squares).
    """
    e = y - y_d
    e = e.at[1].set(_wrap(e[1])).at[5].set(_wrap(e[5]))
    tmap = constraint_map(idx, kin, data, stance, perm)
    jy = jac @ tmap
    rate_full = jac @ data.qvel
    rate_motor = jy @ data.qvel[perm[:9]]
    de = jnp.where(_TORSO_SLOTS | _STANCE_LEG_SLOT, rate_full, rate_motor) - dy_d
    jtj = jy.T @ jy + ik_damping * jnp.eye(9)
    return e, de, jy, tmap, rate_full, lambda v: jnp.linalg.solve(jtj, jy.T @ v)


def pelvis_yaw_rate(rot: jax.Array, omega_body: jax.Array) -> jax.Array:
    """() d/dt atan2(R_10, R_00) (rad/s) of a body with orientation ``rot`` (3, 3) turning at
    ``omega_body`` (3,) rad/s in its own frame (MuJoCo's free-joint qvel[3:6]).

    ``dR/dt = R [omega]x``; the yaw of the ZYX angles is ``atan2(R_10, R_00)``.
    """
    rdot = rot @ jnp.cross(omega_body, -jnp.eye(3))  # R [w]x: column j is R (w x e_j)
    return (rot[0, 0] * rdot[1, 0] - rot[1, 0] * rdot[0, 0]) / (rot[0, 0] ** 2 + rot[1, 0] ** 2)


def speed_integral_update(
    v_int: jax.Array,
    v_err: jax.Array,
    gain,
    dt: float,
    limit: float,
    command: jax.Array,
    command_prev: jax.Array,
    hold_rate: float | None = None,
) -> jax.Array:
    """(2,) the speed integral after one tick: ``clip(v_int + gain dt v_err, +-limit)``, held
    (unchanged) while ``|command - command_prev| / dt > hold_rate`` on either axis (a ramp;
    ``hold_rate`` None: never held). ``gain``: () or (2,) 1/s; velocities in m/s."""
    new = jnp.clip(v_int + gain * dt * v_err, -limit, limit)
    if hold_rate is None:
        return new
    ramping = jnp.any(jnp.abs(command - command_prev) > hold_rate * dt)
    return jnp.where(ramping, v_int, new)


def foot_in_contact(idx: CassieIndices, kin: CassieKinematics, height: float) -> jax.Array:
    """(2,) bool: the lowest point of each foot capsule is within ``height`` of z = 0."""
    half = 0.08  # capsule half-length of the menagerie foot, m
    low = kin.foot_pos[:, 2] - idx.foot_radius - half * jnp.abs(kin.foot_axis[:, 2])
    return low < height


def make_walking_controller(
    model: mujoco.MjModel, mx: mjx.Model, config: WalkingConfig, dt: float
) -> WalkingController:
    """Builds the walking controller closed over the MJX model.

    Args:
      model: the C model (index tables are read from it on the host).
      mx: ``mjx.put_model(model)``.
      config: controller parameters.
      dt: control period, s.
    """
    idx = cassie_indices(model)
    perms = jnp.asarray(dof_partition(idx))
    kp, kd = jnp.asarray(config.kp), jnp.asarray(config.kd)
    kp_pc = kp if config.passivity_kp is None else jnp.asarray(config.passivity_kp)
    kd_pc = kd if config.passivity_kd is None else jnp.asarray(config.passivity_kd)
    gear = jnp.asarray(idx.gear)
    lo, hi = jnp.asarray(idx.ctrl_range[:, 0]), jnp.asarray(idx.ctrl_range[:, 1])
    body_mass = jnp.asarray(model.body_mass)
    qpos_rate = qpos_rate_fn(model)  # passivity law: d qpos/dt for the jvp of Mbar
    cfg = config

    def init(data: mjx.Data, stance: int = 1) -> WalkingState:
        kin = cassie_kinematics(idx, data)
        sw = 1 - stance
        z3 = jnp.zeros(3)
        first = jnp.asarray(cfg.first_step_fraction * cfg.step_period)
        if cfg.first_step_alip:
            offset = jnp.maximum(jnp.abs(kin.com[1] - kin.foot_pos[stance, 1]), 1e-3)
            t1 = alip_first_step_time(offset, cfg.step_width, cfg.step_period, cfg.com_height)
            first = jnp.clip(t1, 0.1, first)
        return WalkingState(
            time=jnp.zeros(()),
            stance=jnp.asarray(stance, jnp.int32),
            t_step=jnp.zeros(()),
            duration=first,
            step_count=jnp.zeros((), jnp.int32),
            swing_start=kin.foot_pos[sw],
            target=kin.foot_pos[sw],
            td_pos=z3,
            td_target=z3,
            sat_count=jnp.zeros(model.nu, jnp.int32),
            torque=jnp.zeros(model.nu),
            outputs=jnp.zeros(9),
            outputs_des=jnp.zeros(9),
            v_int=jnp.zeros(2),
            command_prev=jnp.zeros(2),
        )

    def period(command: WalkCommand) -> jax.Array:
        t = cfg.step_period + cfg.step_period_slope * jnp.abs(command.velocity[0])
        return jnp.clip(t, 0.25, 0.5)

    def switch(state: WalkingState, kin: CassieKinematics, command: WalkCommand):
        contact = foot_in_contact(idx, kin, cfg.contact_height)
        s = state.t_step / state.duration
        sw = 1 - state.stance
        done = ((s >= cfg.touchdown_phase) & contact[sw]) | (s >= cfg.max_phase)
        return WalkingState(
            time=state.time,
            stance=jnp.where(done, sw, state.stance),
            t_step=jnp.where(done, 0.0, state.t_step),
            duration=jnp.where(done, period(command), state.duration),
            step_count=state.step_count + done,
            swing_start=jnp.where(done, kin.foot_pos[state.stance], state.swing_start),
            target=state.target,
            td_pos=jnp.where(done, kin.foot_pos[sw], state.td_pos),
            td_target=jnp.where(done, state.target, state.td_target),
            sat_count=state.sat_count,
            torque=state.torque,
            outputs=state.outputs,
            outputs_des=state.outputs_des,
            v_int=state.v_int,
            command_prev=state.command_prev,
        )

    def alip_inputs(state, kin, command):
        """Heading-frame ALIP state about the stance foot: (com_rel (2,), ang (2,))."""
        hr = yaw_rotation(command.heading)
        p_st = kin.foot_pos[state.stance]
        com_rel = (hr.T @ (kin.com - p_st))[:2]
        rel = kin.com - p_st
        ang = kin.ang_mom_com + idx.mass * jnp.cross(rel, kin.com_vel)
        return com_rel, (hr.T @ ang)[:2]

    def lateral_range(next_sign):
        lat_lo = jnp.where(next_sign > 0, -cfg.max_width, cfg.min_width)
        lat_hi = jnp.where(next_sign > 0, -cfg.min_width, cfg.max_width)
        return lat_lo, lat_hi

    def retime(state, kin, command):
        """Step-timing adaptation (``WalkingConfig.step_timing``): shortens the current step
        so that its ALIP footstep stays in the swing leg's lateral range; keeps the phase."""
        com_rel, ang = alip_inputs(state, kin, command)
        next_sign = jnp.where(state.stance == 0, 1.0, -1.0)
        curve = alip_footstep_curve(
            com_rel, ang, command.velocity + state.v_int, next_sign, period(command),
            cfg.step_width, idx.mass, cfg.com_height, cfg.alip_mean_speed,
            cfg.alip_vz * kin.com_vel[2],
        )  # fmt: skip
        lat_lo, lat_hi = lateral_range(next_sign)
        s = state.t_step / state.duration
        t_left = state.duration - state.t_step
        lateral = tuple(x[1:] for x in curve)
        t_new = alip_step_time(
            lateral, t_left, cfg.step_timing_min_left, lat_lo[None], lat_hi[None],
            cfg.com_height, cfg.step_timing_tol,
        )[0]  # fmt: skip
        shorten = (s < cfg.freeze_phase) & (t_new < t_left)
        duration = jnp.where(shorten, t_new / jnp.maximum(1.0 - s, 1e-6), state.duration)
        return state._replace(
            duration=duration, t_step=jnp.where(shorten, s * duration, state.t_step)
        )

    def footstep(state, kin, command):
        st = state.stance
        psi = command.heading
        hr = yaw_rotation(psi)
        p_st = kin.foot_pos[st]
        com_rel = (hr.T @ (kin.com - p_st))[:2]
        vel = (hr.T @ kin.com_vel)[:2]
        t_left = jnp.maximum(state.duration - state.t_step, 0.0)
        next_sign = jnp.where(st == 0, 1.0, -1.0)  # next stance is the current swing leg
        v_cmd = command.velocity + state.v_int
        if cfg.footstep == "alip":
            com_rel, ang = alip_inputs(state, kin, command)
            step = alip_footstep(
                com_rel,
                ang,
                t_left,
                v_cmd,
                next_sign,
                period(command),
                cfg.step_width,
                idx.mass,
                cfg.com_height,
                cfg.alip_mean_speed,
                cfg.alip_vz * kin.com_vel[2],
            )
        else:
            step = heuristic_footstep(
                com_rel,
                vel,
                t_left,
                v_cmd,
                next_sign,
                period(command),
                cfg.step_width,
                cfg.heuristic_gain,
            )
        lat_lo, lat_hi = lateral_range(next_sign)
        step = jnp.stack(
            [
                jnp.clip(step[0], -cfg.max_step, cfg.max_step),
                jnp.clip(step[1], lat_lo, lat_hi),
            ]
        )
        world = p_st[:2] + (hr[:2, :2] @ step)
        return jnp.concatenate([world, jnp.array([idx.foot_radius])])

    def desired_outputs(state, kin, data, command, target):
        st, sw = state.stance, 1 - state.stance
        psi = command.heading
        hr = yaw_rotation(psi).T
        rot = kin.pelvis_rot
        psi_p = jnp.arctan2(rot[1, 0], rot[0, 0])
        qadr = jnp.asarray(idx.motor_qpos)
        s = state.t_step / state.duration
        # The swing curves run at swing_phase_scale times the step phase, so that they cross
        # the ground (at curve phase ~0.88) when the step is planned to end (s = 1).
        ref = swing_reference(
            state.swing_start,
            target,
            s * cfg.swing_phase_scale,
            state.duration / cfg.swing_phase_scale,
            cfg.swing_clearance,
            cfg.touchdown_depth,
        )
        r_d = hr @ (ref.pos - kin.hip_pos[sw])
        v_hip = kin.hip_jacp[sw] @ data.qvel
        pol, pol_rate = leg_polar(r_d, (hr @ (ref.vel - v_hip))[:, None])
        _, pol_acc = leg_polar(r_d, (hr @ ref.acc)[:, None])
        q_yaw_st = data.qpos[qadr[st, 1]]
        # Stance leg length that puts the hip at hip_height above the stance foot.
        r_st = kin.hip_pos[st] - kin.foot_pos[st]
        v_st = (kin.hip_jacp[st] @ data.qvel)[:2]
        leg_st, leg_st_rate, leg_st_acc = stance_leg_target(r_st[:2], v_st, cfg.hip_height)
        ff = cfg.law == "passivity" and cfg.passivity_stance_leg_ff
        leg_rate, leg_acc = (leg_st_rate, leg_st_acc) if ff else (0.0, 0.0)
        y_d = jnp.stack(
            [
                0.0,
                q_yaw_st + _wrap(psi_p - psi),
                cfg.torso_pitch,
                leg_st,
                pol[0],
                cfg.swing_yaw_heading * jnp.clip(_wrap(psi - psi_p), -0.35, 0.35),
                pol[1],
                pol[2],
                0.0,
            ]
        )
        z = jnp.zeros(())
        lr, la = z + leg_rate, z + leg_acc
        dy_d = jnp.stack([z, z, z, lr, pol_rate[0, 0], z, pol_rate[1, 0], pol_rate[2, 0], z])
        ddy_d = jnp.stack([z, z, z, la, pol_acc[0, 0], z, pol_acc[1, 0], pol_acc[2, 0], z])
        return y_d, dy_d, ddy_d

    def step(state: WalkingState, data: mjx.Data, command: WalkCommand):
        kin = cassie_kinematics(idx, data)
        state = switch(state, kin, command)
        if cfg.step_timing and cfg.footstep == "alip":
            state = retime(state, kin, command)
        st = state.stance
        perm = perms[st]
        s = state.t_step / state.duration
        target = jnp.where(s < cfg.freeze_phase, footstep(state, kin, command), state.target)
        out = virtual_outputs(idx, kin, data.qpos, st, command.heading)
        if cfg.rigid_outputs:  # legs read on the motor side (springs relaxed), torso from IMU
            dq = spring_release(idx, data, loop_jacobian(idx, data))
            out = out._replace(y=out.y + jnp.where(_TORSO_SLOTS, 0.0, out.jac @ dq))
        y_d, dy_d, ddy_d = desired_outputs(state, kin, data, command, target)
        e, de, jy, tmap, rate_full, solve = output_errors(
            idx, kin, data, out.y, out.jac, y_d, dy_d, st, perm, cfg.ik_damping
        )  # eq. 3.9
        e_q, de_q = solve(e), solve(de)
        mass_matrix = mjx.full_m(mx, data)
        if cfg.law == "pd":
            red = reduced_model(
                idx, kin, data, mass_matrix, st, perm, body_mass, flat=True, ankle_locked=True
            )
            tau = -kp * e_q - kd * de_q + red.gbar_static  # eq. 3.10 + gravity
            # Not in eq. 3.10: optional feedforward Mbar qdd_r of the output accelerations
            # (the swing curve's), through the same output-to-joint map.
            tau = tau + cfg.pd_feedforward * (red.mbar @ solve(ddy_d))
        else:
            # Line-contact stance foot, free stance ankle (eq. 4.10-4.15), and d Mbar/dt
            # along qdot for Cbar = 1/2 d Mbar/dt (bttamp.control._passivity).
            qrate = qpos_rate(data.qpos, data.qvel)
            qd_a = data.qvel[perm[:9]]

            def output_rate(dq, kq):  # J_y(q) qdot_a on the stance manifold
                jac = virtual_outputs(idx, kq, dq.qpos, st, command.heading).jac
                return jac @ constraint_map(idx, kq, dq, st, perm) @ qd_a

            if cfg.passivity_base_rate:  # swing rates: true pelvis twist, rigid swing leg
                rate_rigid = measured_base_output_rates(out.jac, tmap, data.qvel, perm)
                de = jnp.where(_TORSO_SLOTS | _STANCE_LEG_SLOT, rate_full, rate_rigid) - dy_d
            if cfg.passivity_heading_rate:
                de = de.at[1].set(-pelvis_yaw_rate(kin.pelvis_rot, data.qvel[3:6]))
            if cfg.passivity_base_rate or cfg.passivity_heading_rate:
                de_q = solve(de)
            if cfg.passivity_stance_leg_blend > 0.0:
                w = jnp.clip(s / cfg.passivity_stance_leg_blend, 0.0, 1.0)
                w = w * w * (3.0 - 2.0 * w)
                e_q, de_q = solve(e.at[3].multiply(w)), solve(de.at[3].multiply(w))
            extra = output_rate if cfg.passivity_jdot else None
            red, mbar_rate, jdot_qd = reduced_model_rate(
                idx, mx, data, qrate, st, perm, body_mass, extra
            )
            # qdd_r from ydd_d = J_y qdd_a + Jdot_y qdot_a (without passivity_jdot: J_y qdd_a).
            qdd_r = solve(ddy_d - jdot_qd) if cfg.passivity_jdot else solve(ddy_d)
            tau = passivity_torque(red, mbar_rate, qdd_r, e_q, de_q, kp_pc, kd_pc)  # eq. 4.17
            if cfg.passivity_stance_yaw_limit is not None:
                lim_yaw = cfg.passivity_stance_yaw_limit
                tau = tau.at[1].set(jnp.clip(tau[1], -lim_yaw, lim_yaw))
        acts = controlled_actuators(idx, st)
        raw = jnp.zeros(model.nu).at[acts].set(tau / gear[acts])
        if cfg.law == "passivity" and cfg.passivity_stance_foot_kp is not None:
            toe_act = jnp.asarray(idx.motor_act)[st, 4]
            tau_toe = foot_pitch_torque(
                kin.foot_axis[st], kin.foot_jacr[st], data.qvel, jnp.asarray(idx.motor_dof)[st, 4],
                cfg.passivity_stance_foot_kp, cfg.passivity_stance_foot_kd,
            )  # fmt: skip
            raw = raw.at[toe_act].set(tau_toe / gear[toe_act])
        ctrl = jnp.clip(raw, lo, hi)
        sat = (raw < lo) | (raw > hi)
        # Integral speed correction (heading frame), so the mean speed meets the command.
        v_err = command.velocity - (yaw_rotation(command.heading).T @ kin.com_vel)[:2]
        lim = cfg.speed_integral_limit
        gain = cfg.speed_integral_gain
        if cfg.speed_integral_lateral_gain is not None:
            gain = jnp.array([gain, cfg.speed_integral_lateral_gain])
        v_int = speed_integral_update(
            state.v_int, v_err, gain, dt, lim, command.velocity, state.command_prev,
            cfg.speed_integral_hold_rate,
        )  # fmt: skip
        new = state._replace(
            v_int=v_int,
            command_prev=command.velocity,
            time=state.time + dt,
            t_step=state.t_step + dt,
            target=target,
            sat_count=state.sat_count + sat,
            torque=ctrl,
            outputs=out.y,
            outputs_des=y_d,
        )
        return ctrl, new

    return WalkingController(init=init, step=step, indices=idx)


def motor_names(model: mujoco.MjModel) -> list[str]:
    """Actuator names in ctrl order."""
    return [model.actuator(i).name for i in range(model.nu)]


__all__ = [
    "LAW_DEFAULTS",
    "WalkCommand",
    "WalkingConfig",
    "WalkingController",
    "WalkingState",
    "foot_in_contact",
    "make_walking_controller",
    "motor_names",
    "pelvis_yaw_rate",
    "speed_integral_update",
]
