"""Second refinement stage of the TO-feasibility table (issue 12, Deliver 4): every feasible
OWS primitive is tracked in batched MJX by the walking controller; transitions the robot
cannot track are removed.

"Track" here, concretely (one OWS = one step of the swing foot w, thesis §3.3.6):

1. **Start**: the full menagerie Cassie (``bttamp.sim.CassieEnv``: springs, rods and the
   foot-crank linkage, contacts) is put in the primitive's initial apex state: its rigid TO
   coordinates (ZYX-Euler base, leg joints) at the first stage point mapped onto the full
   model (``to_full_state``: free-joint quaternion and body-frame angular velocity, springs
   at rest, the passive rod / crank / plantar-rod coordinates and rates solved from the four
   ``connect`` equalities with C MuJoCo).
2. **Follow**: ``bttamp.control.make_walking_controller`` (public API only), started in the
   phase its state machine has at an apex: the swing foot w mid-step, at phase s0 = 0.5 of a
   step of duration T0 / (1 - s0) (the planned touch-down is the primitive's, T0 later), with
   the lift-off point and swing clearance that put the controller's swing curve
   (``swing_reference``) through the primitive's apex swing-foot point at s0 (the OWS NLP's
   ``swing_apex`` rows keep that point mid-swing). Until the first touch-down the footstep
   planner is frozen (``freeze_phase = 0``) on the primitive's foot placement (``target``:
   the capsule centre of the landing foot at the primitive's touch-down); after it, the
   unmodified controller (ALIP footstep) lifts s for the next step, of period 2 T1 (domain 2
   ends at the apex, half of that step). Heading command 0, velocity command the end
   keyframe's; stance hip / ALIP CoM heights the primitive's at its start (``match_height``)
   plus ``hip_offset``.
3. **Verdict** (``track_verdict``) at the tracked step's apex, T1 after the first touch-down
   (the controller's phase 0.5 of the new step, whatever its touch-down timing; the record
   at the fixed time T0 + T1 is kept under ``t_`` keys): not fallen (the environment's
   health flags) and finite, exactly one touch-down so far with the swing foot now in
   stance, the touch-down point within ``foot_tol`` of the target (horizontal), and the end
   apex state - CoM position relative to the new stance-foot capsule centre and CoM velocity,
   (x, y) - within one cell width of the primitive's own end apex (its end state on the full
   model, ``end_com`` - ``target``, ``end_com_vel``) per axis (the phase-space cells'
   margins, ``CandidateSpec`` sag/lat pos/vel margins: 0.04 / 0.02 m, 0.1 / 0.12 m/s).

**Direct tracking** (``track_direct``, session 5): the walking controller above tracks a
primitive only indirectly (its own swing curve and footstep); ``track_direct`` tracks the
primitive itself with ``bttamp.control.make_primitive_controller`` (PD on the Table 3.1
outputs, eq. 3.9-3.10, whose desired outputs are the primitive's own: the outputs and rates
of every stage point on the full model - ``tracking_inputs``' ``ref_`` keys - joined by
cubic Hermite curves in time, or on the CoM clock; domain 1 from the actual touch-down; the
real leg's spring deflection compensated; see that module). Same start (the first stage
point), same verdict at the end apex (T1 after the touch-down); no hand-over to the walking
controller after it. C MuJoCo plant by default (CPU), MJX for the GPU.

Measured (session 5, CPU here, 2 cores at load 7-10, nice 10; C MuJoCo plant, the 28
re-checked primitives of ``results/gait_library/s4_apex30``, one vmapped batch per variant:
57-77 CPU s each incl. compile). Each row adds to the one above unless it says otherwise;
medians over the 28 of |error| at the end apex, cells = inside the cell (of 28) for
pos x / pos y / vel x / vel y (0.04 / 0.02 m, 0.1 / 0.12 m/s):

  ==============================  =======  =====  ==============  ==============  ============
  controller (PrimitiveConfig)    tracked  foot   |pos| x, y (m)  |vel| x, y      cells
                                           (m)                    (m/s)
  ==============================  =======  =====  ==============  ==============  ============
  thesis: passive stance ankle,   0 (1 f.) 0.027  0.085, 0.038    0.49, 0.04      5/5/0/21
  gravity ff, walking gains
  primitive's u_TO as ff + its    0        0.052  0.074, 0.019    0.33, 0.10      4/15/1/17
  stance-ankle torque (not above)
  swing foot pitch kp 400, kd 8   0 (1 f.) 0.023  0.136, 0.056    0.58, 0.04      1/5/0/24
  + Mbar qdd_d (accel. ff 1)      0        0.018  0.116, 0.012    0.51, 0.07      0/22/0/23
  + trailing-leg lift-off 5 cm    0        0.018  0.098, 0.007    0.42, 0.04      1/22/0/27
  + stance-ankle CoM-velocity     0        0.018  0.065, 0.007    0.24, 0.04      2/24/0/27
    feedback 60 N m/(m/s)
  ankle gain 150                  9        0.017  0.035, 0.011    0.11, 0.05      17/26/10/27
  ankle gain 300 (limit 20 N m)   13       0.019  0.020, 0.007    0.06, 0.04      20/19/22/25
  ankle gain 300, limit 35 N m    **16**   0.020  0.018, 0.012    0.045, 0.043    23/20/23/22
  (the defaults)
  ==============================  =======  =====  ==============  ==============  ============

Against the walking controller's (indirect) 2 of 28 in session 4. The defaults touch down
13 ms early (median) at +0.024 m/s; failures: 8 end CoM position (mostly lateral), 3 end
velocity, 1 touch-down 5+ cm off. Measured but not kept: the CoM clock (``clock="com"``: the
sagittal apex position comes in, 23/28 at ankle 150, but the lateral state leaves its cell,
3/28: 0 tracked), the primitive's stance-ankle torque added to the ankle-150 setup (4
tracked). What the measurements showed (``log=True``, prim. 1): without the ankle feedback
the robot is +0.15 m/s fast at the touch-down (a passive ankle puts the ground reaction
through the ankle; the TO's flat stance foot has ~10 N m of ankle torque, a CoP 3 cm off)
and keeps speeding up after it: the trailing leg's loaded springs push forward with
100-180 N for ~30 ms of double support (the TO lifts that foot at the touch-down), then it
scuffs the ground; the primitive decelerates 0.63 -> 0.47 m/s in 84 ms over the new foot.
The loaded stance leg no longer sags (``springs="measured"``: the CoM height at the
touch-down within 4 mm of the primitive's, against 6.5 cm low for the walking controller);
the defaults with ``springs="none"`` (motor-side outputs): CoM 3.9 cm low at a touch-down
134 ms early, every landing 5+ cm off (median 0.195 m), 0 tracked. The defaults with
``feedforward="primitive"`` (u_TO on the 9 joints instead of gravity compensation): 1
tracked (lateral position off the cell, 1 of 28 inside; foot 3.7 cm).
The MJX plant (``plant="mjx"``, the defaults, the first 2 of the 28, CPU here: 113 CPU s,
mostly compile) tracks the same 2 as the C plant, end-apex errors within 4 mm and 0.02 m/s
of the C plant's. Not done: the hand-over to the walking controller after the end apex.

Session 6 (CPU here, 2 cores at load 6-9, nice 10; C plant; the session-5 library,
``results/gait_library/full_s5_track``: 592 re-checked primitives). **Why the landings missed**
(session-5 defaults: 139 tracked; first failed test: touch-down > 5 cm off 201, end CoM position
188, fell 45, end CoM velocity 19): the primitives' own swing paths. Their swing foot (capsule
centre at the stage points, domain 0) peaks 0.29 m high (median; p90 0.58, max 0.77) from a
0.13 m apex: 289 of 592 kick it above 0.3 m, and they are the costly ones (corr. with the
solver's sum |u|^2: 0.81; median cost 12.5e3 against 7.0e3 below 0.2 m) - IPOPT's feasible stop
(``termination="feasible"``) leaves them unoptimised. 157 of the 201 landing misses and 43 of
the 45 falls are such primitives; below 0.2 m 99 of 185 were tracked, above 0.3 m 11 of 289.
Tracking the kick slides the stance foot (up to 10 cm, logged) and the robot touches down 4-13 %
early, 10-40 cm off. Neither the stance foot slipping on the good ones (|slip| at the
touch-down: median 9 mm, p90 2.5 cm, stratified 60) nor the reference's footstep (the target is
the primitive's own landing capsule centre) is the cause. ``swing_path="direct"`` (one Hermite
segment per domain between the primitive's end knots, its rates there kept) drops the kick.

Variants on a stratified 60 (proportional to the session-5 reasons, seed 0; 63-77 CPU s each
incl. compile); first failed test (TD touch-down, POS/VEL end CoM, FELL):

  ========================================  =======  ===========================  ===========
  variant (PrimitiveConfig)                 tracked  TD / POS / VEL / FELL        cell test
  ========================================  =======  ===========================  ===========
  session-5 defaults                        14       20 / 19 / 2 / 5              9
  swing_path "direct" (**new default**)     **15**   16 / 25 / 4 / 0              10
  direct, start rate 0 (swing_start_rate)   6        41 / 9 / 1 / 3               1
  direct + 3 cm mid-swing clearance         15       24 / 18 / 2 / 1              10
  direct + liftoff 0.08 (0.05)              15       16 / 26 / 3 / 0              11
  direct + liftoff_phase 0.25 (0.4)         13       16 / 26 / 5 / 0              12
  direct + ankle gain 500, limit 50 N m     0        34 / 14 / 1 / 11             -
  direct + ankle_pos_gain 1500 N m/m        5        32 / 14 / 3 / 6              -
  direct + place_gain (0, 0.3 s), ramp 0    0        44 / 16 / 0 / 0              -
  direct + place_gain (0, 0.25 s) from 0.7  14       35 / 8 / 3 / 0               6
  direct + place_gain (0.15, 0.25 s) 0.7    15       36 / 7 / 2 / 0               -
  ========================================  =======  ===========================  ===========

With "direct" the end-apex errors shrink (medians over 60, |pos| x 0.078 -> 0.026 m, vel x
0.102 -> 0.072 m/s) and nothing falls; what is left is lateral: 37 of 60 end > 0.02 m off
sideways (bias -0.021 m, -0.093 m/s). That is the lateral LIP diverging from the touch-down
state over T1: e(T1) = e0 cosh(w T1) + (de0 / w) sinh(w T1) with the touch-down errors (CoM y
-0.011 m, vy -0.03 m/s; w = 3.3 /s, T1 0.31 s) gives -0.028 m and -0.089 m/s against the
measured -0.029 / -0.093. A late footstep correction (``place_gain``, the CoM velocity error
from 70 % of T0) fixes the end state (POS 25 -> 7-8) but moves the landing past 5 cm (TD 16 ->
35-36): with a world-frame foot tolerance of 5 cm the two tests trade, the count stays 14-15.
The touch-down state itself is ahead (CoM +2.3 cm, +0.064 m/s at 3 % early contact; landing
+3.5 / -1.8 cm in x / y); stiffer stance-ankle feedback tips the capsule foot (falls).

**Whole library, "direct"** (C plant, one batch, 165 CPU s): **163 of 592 tracked** (139 with
the session-5 defaults; 115 in both, 24 only then, 48 only now; the same 163 in-process,
``bttamp run configs/gait_library_full.yaml run=full_s5_track_s6 track=true termination=feasible
collision_substeps_end=-1`` with full_s5's sweep copied in: table 392 cell transitions after the
re-check -> **34** after tracking, 28 in session 5); first failed test: touch-down
off 164, end CoM position 219, velocity 31, fell 15. Tracked by the swing peak of the primitive:
< 0.2 m 116 of 185, 0.2-0.3 m 28 / 118, 0.3-0.4 m 16 / 104, > 0.4 m 3 / 185. Medians: foot
0.038 m, |pos| 0.030 / 0.025 m, |vel| 0.074 / 0.095 m/s. The session-6 library
(``results/gait_library/full_s6``, ``termination="first_feasible"``, 673 re-checked; tracked
in-process as ``run=full_s6_track track=true`` with its sweep copied in, 375 s wall, load 7-8):
**148 of 673** tracked, table 526 -> 30 transitions; first failed test: touch-down 187, end
position 280, velocity 37, fell 21; end in the table cells 119, ``end_test="cell"`` 104. Its
swing feet kick as high (peak median 0.27 m, 298 of 673 above 0.3 m; tracked: < 0.2 m 103 of
232, > 0.3 m 16 of 298).

**Thresholds** against what the synthesizer needs. ``foot_tol`` 0.05 m: half the smallest gap
between step classes (widths -0.05 / 0.25 / 0.35 m, lengths 0.15 m apart): a landing within it
is nearer its own (l, w) class than any other; kept (world frame; the stance foot slips ~1 cm on
the tracked ones, so a stance-foot-relative test would count the same). ``pos_tol`` /
``vel_tol`` (one cell width about the primitive's own end apex) are not the table's semantics:
the entry feasible[cs, cl, f, ns, nl, l, w] asserts that the step ends in the cells (ns, nl).
In the sagittal axis that is stricter (the keyframe is the cell centre: +-0.02 m, +-0.05 m/s,
half the widths, and the primitive's own full-model end apex sits off it, up to 0.06 m/s: 75 of
592 are outside ns even before tracking), in the lateral axis looser (the outer lateral cells
are unbounded; the primitives' end states lie deep inside, coordinate margin 0.24-0.5 at
p10-p90). ``TrackConfig(end_test="cell")`` is that test (``end_cells``; ``gait_library``
reports both counts): session-5 defaults 99 of 592, "direct" 110 (73 pass both tests, 130 end
in their cells at all).
``end_test`` stays "margin" by default until the lead decides; a cell test wants the end
keyframe, not the primitive's own full-model end, as the thing the solver hits (the
rigid-to-full mapping moves the end velocity by 0.028 m/s median).

**Batched MJX, whole library, CPU here** (``plant="mjx"``, "direct", 8 batches of 74 in one
compile, resumable; ``benchmarks/trajopt_track.py --direct --plant mjx --batch 74 --resume``,
results/gait_library_track/s6_mjx_full): **156 of 592 tracked** against the C plant's 163 (145
by both; the same verdict for 563 of 592, the same first reason for 513; the 29 that differ sit
at a threshold). Per primitive, MJX against C: end CoM 2.8 mm apart (median; p90 1.8 cm), end
CoM velocity 0.024 m/s (p90 0.17), touch-down point 1.6 mm (p90 7.6 mm), touch-down time 1 ms.
350 CPU s in all (about 0.19 ms CPU per robot-step after a ~100 s compile; 15 min wall at load
9), against 165 CPU s for the C plant; rerunning the command loads the 8 saved batches (0.35 CPU
s, the same 156).

**Hand-over** (``track_direct(..., handover=3)``, C plant, the default PD ``WalkingConfig``,
commanded the end keyframe's sagittal speed and lateral 0): of 8 tracked crossed-leg
primitives of the 60 (end lateral apex speed 0.3-0.9 m/s away from the new stance foot) all 8
fell 0.39-0.55 s after the hand-over (0-1 controller steps); of the 6 tracked primitives with
the smallest lateral end speed, the one wide step walked its 3 steps, the 5 crossed ones (|vy|
0.13-0.25 m/s) fell after 2-3 controller steps (1.1-1.24 s). The walking controller's
footstep range keeps each swing foot on its own side, so it cannot take the step that a
crossed-leg end state needs (the synthesizer chains another primitive there instead).

The module needs numpy, mujoco, jax and ``bttamp.control`` / ``bttamp.sim`` only (no casadi),
so the MJX stage runs on a GPU node whose wheels have no casadi: ``tracking_inputs`` (host,
C MuJoCo) writes a small npz and ``track_primitives`` (MJX, vmapped over primitives) reads
it; ``benchmarks/trajopt_track.py`` loads this file without importing ``bttamp.trajopt``.

Measured (session 3, CPU here, 2 cores at load ~20; the first two primitives of the session-2
library, PD law): the rollout runs (one touch-down each, not fallen, lateral CoM within
1 cm of the target, touch-down 3-6 cm short of the target), but neither is tracked: at the end
apex the CoM is 0.35-0.38 m past the new stance foot at 1.7-1.8 m/s against the primitive's
0 m and 0.5 m/s (the robot pitches forward, CoM height 0.80-0.82 m against 0.88 m), with the
gait's or the primitive's hip/CoM heights alike. These primitives start with the swing foot
0.39 m high and 0.54 m ahead of the stance foot (median over the 671 re-checked primitives:
0.52 m high): the OWS keyframes fix the CoM state and the foot placement only, so the apex
swing-foot state is whatever the feasible (not optimal) IPOPT stop left. 130-140 CPU s, almost
all XLA compile (15-21 min wall at that load); the GPU command is in
``benchmarks/trajopt_track.py``.

Measured (session 4, CPU here, 2 cores at load 25-37, PD law, nice 10): the 28 re-checked
primitives of ``results/gait_library/s4_apex30`` (``swing_apex`` on: swing foot 0.11-0.13 m
up, 0.14-0.15 m ahead of the stance foot at the start apex), one vmapped batch per run
(28 rollouts: 164 CPU s; 56: 141 CPU s; 84: 193 CPU s; mostly XLA compile). None fell at
offsets 0-0.14; every rollout made exactly one touch-down. Per stance hip-height offset
(``hip_offset``; medians over the 28):

  =========  =======  ============  ==========  ================  ===========  ==========
  hip_offs.  tracked  foot err (m)  td CoM z    td CoM vx error   apex CoM x   apex vx
                                    error (m)   (m/s)             error (m)    error (m/s)
  =========  =======  ============  ==========  ================  ===========  ==========
  0          0        0.040         -0.065      +0.18             +0.23        +0.72
  0.03       0        0.023         -0.022      +0.14             +0.20        +0.61
  0.06       0        0.017         +0.016      +0.09             +0.15        +0.52
  0.10       2        0.017         +0.063      +0.04             +0.09        +0.34
  0.14       0        0.067         +0.092      -0.03             +0.01        +0.12
  0.18       0 (2 f.) 0.121         +0.100      -0.08             -0.02        -0.08
  =========  =======  ============  ==========  ================  ===========  ==========

(touch-down 3-44 ms early at offset 0, -13..+6 ms at 0.1; lateral apex errors at offsets 0-0.1,
medians of |e|: 0.016-0.030 m and 0.04-0.11 m/s, about one cell). Two causes, measured: (1) the
stance leg sags: the controller holds the hip height on the motor side (``rigid_outputs``) while
the loaded springs shorten the real leg, so at offset 0 the CoM is 6 cm below the primitive's at
the touch-down (0.81 against 0.87 m; the TO model's springs are rigid at rest) and the lost
height is forward speed; about +0.045 m of offset restores the height. (2) With the height
matched (0.06) the touch-down state is close (vx +0.09 m/s, foot 1.7 cm) but by the next apex
the CoM is 0.15 m past where the primitive has it at +0.5 m/s: the primitive decelerates after
landing (0.62 -> 0.5 m/s, 0.08 of it in the plastic impact, then a LIP-like stance at 0.88 m)
and the controlled robot does not, so within one step the controller does not produce the
primitive's post-impact CoM velocity; a taller stance (0.1) slows it (2 of 28 tracked, 5 within
two cells) at a CoM 6 cm higher than the primitive's; taller still (0.14, 0.18) the sagittal
apex state comes inside its cell (12 / 8 of 28 in position) but the nearly straight legs miss
the foot placement (6.7 / 12 cm) and the lateral cell (|y| 0.08 / 0.15 m), and two fall: no
offset tracks, 0.1 is the best of those measured. The sagittal cell (0.04 m, 0.1 m/s) is the
binding test: 0-3 of 28 inside it against 7-18 inside the lateral position cell and 15-23 inside
the lateral velocity cell.

The apex as a phase-space event instead of a time (``x_`` records: the CoM as far past the
new foot as at the primitive's end apex; offset 0.1, 28 rollouts, 128 CPU s): reached 0.11 s
before T0 + T1 (median) at vx +0.26 m/s and |vy| 0.24 m/s off, 2 tracked again - the errors
are in the dynamics, not in when the verdict looks. The passivity law (offsets 0.1 / 0.06,
56 rollouts, 214 CPU s): 0 tracked; sagittal apex errors about the PD law's (x +0.11 / +0.13
m, vx +0.33 / +0.42 m/s), lateral position worse (|y| 0.06 m, 4 of 28 inside the cell).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

__all__ = ["TrackConfig", "to_full_state", "tracking_inputs", "track_primitives"]
__all__ += ["track_verdict", "euler_zyx_quat", "track_direct", "primitive_references"]
__all__ += ["end_cells"]

# rigid-model foot capsule ends (bttamp.trajopt._cassie_model.FOOT_TOE / FOOT_HEEL); copied
# so that this module does not import the casadi side of the package (tests check equality)
FOOT_TOE = (-0.052821, 0.092622, 0.0)
FOOT_HEEL = (0.069746, -0.010224, 0.0)
LEGS = ("left", "right")


@dataclasses.dataclass(frozen=True)
class TrackConfig:
    """Tolerances of the tracking verdict (SI units)."""

    foot_tol: float = 0.05  # m, horizontal touch-down error against the primitive's target
    pos_tol: tuple[float, float] = (0.04, 0.02)  # m, end CoM (x, y) rel. stance foot: the
    # sagittal / lateral position cell widths (CandidateSpec.sag/lat_pos_margin)
    vel_tol: tuple[float, float] = (0.1, 0.12)  # m/s, end CoM velocity (x, y): the velocity
    # cell widths (CandidateSpec.sag/lat_vel_margin)
    # the end-apex test: "margin" (pos_tol / vel_tol about the primitive's own end apex) or
    # "cell" (the end apex in the table cells (ns, nl) of the transition: what the
    # synthesizer's entry feasible[cs, cl, f, ns, nl, l, w] asserts; needs track_verdict's
    # partitions and inputs["index"])
    end_test: str = "margin"

    def __post_init__(self):
        if self.end_test not in ("margin", "cell"):
            raise ValueError(f"TrackConfig.end_test: expected 'margin' or 'cell', got "
                             f"{self.end_test!r}")  # fmt: skip


# ------------------------------------------------------------------ TO state -> full model
def euler_zyx_quat(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll) (the TO model's base hinges, in order)."""
    out = np.zeros(4)
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(out, np.array([0.0, 0.0, 1.0]), yaw)
    mujoco.mju_axisAngle2Quat(q, np.array([0.0, 1.0, 0.0]), pitch)
    mujoco.mju_mulQuat(out, out.copy(), q)
    mujoco.mju_axisAngle2Quat(q, np.array([1.0, 0.0, 0.0]), roll)
    mujoco.mju_mulQuat(out, out.copy(), q)
    return out


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _kin(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray) -> None:
    """Positions and the quantities ``mj_jac`` reads (cdof, subtree CoMs) at ``qpos``."""
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)


def _connect_rows(m: mujoco.MjModel, d: mujoco.MjData):
    """Residuals (3 per connect equality, world, m) and their (3 k, nv) Jacobian."""
    res, jac = [], []
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT:
            continue
        pts = []
        for body, local in (
            (m.eq_obj1id[e], m.eq_data[e, 0:3]),
            (m.eq_obj2id[e], m.eq_data[e, 3:6]),
        ):
            p = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
            J = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, J, None, p, body)
            pts.append((p, J))
        res.append(pts[0][0] - pts[1][0])
        jac.append(pts[0][1] - pts[1][1])
    return np.concatenate(res), np.vstack(jac)


def to_full_state(
    full: mujoco.MjModel, to_joints: tuple[str, ...], q: np.ndarray, v: np.ndarray,
    iters: int = 60,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The full model's (qpos (nq,), qvel (nv,)) for rigid TO coordinates (q, v).

    ``to_joints``: the TO model's joint names in coordinate order (``tree.joint_names``: base
    x, y, z, yaw, pitch, roll, then leg hinges, 1 coordinate each). Leg hinges map by name;
    springs (joints absent from the TO model among hinges with stiffness) stay at 0; the
    remaining joints (achilles-rod balls, foot crank, plantar rod) are solved so that every
    ``connect`` equality holds (Gauss-Newton on their coordinates, then least squares for
    their rates with J_eq qvel = 0). Raises ValueError naming the joint when a TO joint is
    missing from ``full``, or when the equalities cannot be closed (residual > 1e-6 m).
    """
    q, v = np.asarray(q, float), np.asarray(v, float)
    d = mujoco.MjData(full)
    qpos, qvel = full.qpos0.copy(), np.zeros(full.nv)
    base = {n: i for i, n in enumerate(to_joints) if n.startswith("base-")}
    qpos[0:3] = q[[base["base-x"], base["base-y"], base["base-z"]]]
    yaw, pitch, roll = (q[base[f"base-{k}"]] for k in ("yaw", "pitch", "roll"))
    qpos[3:7] = euler_zyx_quat(yaw, pitch, roll)
    Rz, Ry, Rx = _rot(2, yaw), _rot(1, pitch), _rot(0, roll)
    rates = v[[base["base-yaw"], base["base-pitch"], base["base-roll"]]]
    w_world = rates[0] * np.array([0, 0, 1.0]) + rates[1] * (Rz @ [0, 1.0, 0])
    w_world = w_world + rates[2] * (Rz @ Ry @ [1.0, 0, 0])
    qvel[0:3] = v[[base["base-x"], base["base-y"], base["base-z"]]]
    qvel[3:6] = (Rz @ Ry @ Rx).T @ w_world  # free joint: body-frame angular velocity
    mapped = np.zeros(full.nv, bool)
    mapped[0:6] = True
    for i, name in enumerate(to_joints):
        if name in base:
            continue
        jid = mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"to_full_state: TO joint {name!r} is not in the full model")
        qpos[full.jnt_qposadr[jid]], qvel[full.jnt_dofadr[jid]] = q[i], v[i]
        mapped[full.jnt_dofadr[jid]] = True
    free = np.zeros(full.nv, bool)  # coordinates closed by the equalities
    for j in range(full.njnt):
        dof, name = full.jnt_dofadr[j], full.joint(j).name
        if mapped[dof] or full.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            continue
        if full.jnt_stiffness[j] > 0:  # springs: rigid at rest in the TO model
            qpos[full.jnt_qposadr[j]] = full.qpos_spring[full.jnt_qposadr[j]]
            continue
        n = 3 if full.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1
        free[dof : dof + n] = True
        del name
    _kin(full, d, qpos)
    r, J = _connect_rows(full, d)
    for _ in range(iters):  # Gauss-Newton with step halving (the rods' balls are nonlinear)
        if np.abs(r).max() < 1e-11:
            break
        dq = np.zeros(full.nv)
        dq[free] = -np.linalg.lstsq(J[:, free], r, rcond=None)[0]
        for alpha in 0.5 ** np.arange(12):
            trial = qpos.copy()
            mujoco.mj_integratePos(full, trial, dq, alpha)
            _kin(full, d, trial)
            r2, J2 = _connect_rows(full, d)
            if r2 @ r2 < r @ r:
                qpos, r, J = trial, r2, J2
                break
        else:
            break
    _kin(full, d, qpos)
    r, J = _connect_rows(full, d)
    if np.abs(r).max() > 1e-4:  # the feasibility stop holds the TO's own loop rows to 1e-4
        raise ValueError(f"to_full_state: connect equalities left open by {np.abs(r).max():.3g} m "
                         "(the TO loops do not close in the full model)")  # fmt: skip
    qvel[free] = -np.linalg.lstsq(J[:, free], J[:, ~free] @ qvel[~free], rcond=None)[0]
    return qpos, qvel


def _foot_centre(m: mujoco.MjModel, d: mujoco.MjData, leg: str) -> np.ndarray:
    b = m.body(f"{leg}-foot").id
    local = 0.5 * (np.asarray(FOOT_TOE) + np.asarray(FOOT_HEEL))
    return d.xpos[b] + d.xmat[b].reshape(3, 3) @ local


def tracking_inputs(lib, keep: np.ndarray, full: mujoco.MjModel, to_joints,
                    reference: bool = True) -> dict:  # fmt: skip
    """Per kept primitive, what ``track_primitives`` / ``track_direct`` need (host, C MuJoCo).

    Args:
      lib: a ``GaitLibrary`` (q, v at the stage points, durations, params, stance).
      keep: (n,) bool, the primitives to track (e.g. solver-feasible and re-check passed).
      full: the simulation model (``CassieEnv(...).mj_model``).
      to_joints: the TO model's joint names in coordinate order.

    Returns ``{"row": (k,) library rows, "index": (k, 7) their table index (cs, cl, f, ns, nl,
    l, w), "qpos": (k, nq), "qvel": (k, nv), "stance": (k,) 0/1,
    "target": (k, 3) m world landing capsule centre, "durations": (k, 2) s, "end_pos": (k, 2)
    m CoM rel. new stance foot centre, "end_vel": (k, 2) m/s, "start_foot": (k, 3) m swing foot
    capsule centre at the start, "td_com" / "td_com_vel": (k, 3) the primitive's CoM at the
    touch-down (pre-impact), "end_com" / "end_com_vel" / "end_swing_foot": (k, 3) at its end
    apex (world, m, m/s)}`` (numpy arrays, savable with ``np.savez``); with ``reference``
    also every stage point on the full model, the knots of ``track_direct``'s desired
    outputs: ``"ref_t": (k, 2, P) s from each domain's start, "ref_qpos": (k, 2, P, nq),
    "ref_qvel": (k, 2, P, nv), "ref_u": (k, 2, P, nu) N m`` joint torques (the TO model's
    actuators are the full model's, in order).
    """
    rows = np.flatnonzero(np.asarray(keep, bool))
    d = mujoco.MjData(full)
    keys = ("qpos", "qvel", "target", "start_foot", "td_com", "td_com_vel", "end_com",
            "end_com_vel", "end_swing_foot")  # fmt: skip
    out = {k: [] for k in keys}

    def at(i, j, col):  # full-model state at stage point col of domain j; CoM pos, vel
        qpos, qvel = to_full_state(full, to_joints, lib.q[i, j, :, col], lib.v[i, j, :, col])
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(full, d)
        mujoco.mj_subtreeVel(full, d)
        return qpos, qvel, d.subtree_com[0].copy(), d.subtree_linvel[0].copy()

    for i in rows:
        swing = LEGS[1 - int(lib.stance[i])]
        qpos, qvel, _, _ = at(i, 0, 0)
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        out["start_foot"].append(_foot_centre(full, d, swing))
        _, _, com, comv = at(i, 0, -1)
        out["target"].append(_foot_centre(full, d, swing))
        out["td_com"].append(com)
        out["td_com_vel"].append(comv)
        _, _, com, comv = at(i, 1, -1)
        out["end_com"].append(com)
        out["end_com_vel"].append(comv)
        out["end_swing_foot"].append(_foot_centre(full, d, LEGS[int(lib.stance[i])]))
    res = {k: np.array(v, float).reshape(len(rows), -1) for k, v in out.items()}
    if reference:
        res.update(_stage_points(lib, rows, full, to_joints))
    res.update(
        row=rows, stance=np.asarray(lib.stance)[rows].astype(np.int32),
        index=np.asarray(lib.index)[rows].astype(np.int32),
        durations=np.asarray(lib.durations)[rows].astype(float),
        end_pos=np.asarray(lib.params)[rows, 4:6].astype(float),
        end_vel=np.asarray(lib.params)[rows, 6:8].astype(float),
    )  # fmt: skip
    return res


def _stage_points(lib, rows: np.ndarray, full: mujoco.MjModel, to_joints) -> dict:
    """``ref_`` keys of ``tracking_inputs``: every stage point of the rows on the full model."""
    from bttamp.trajopt._ows import TABLES  # host side only (the GPU node has no casadi)

    tau = np.asarray(TABLES[str(lib.table)].tau)
    n, P = int(lib.n_intervals), lib.q.shape[-1]
    if P != n * (len(tau) - 1) + 1:
        raise ValueError(f"tracking_inputs: {P} stage points per domain do not fit "
                         f"{n} intervals of table {lib.table!r}")  # fmt: skip
    frac = np.concatenate([(k + tau[:-1]) / n for k in range(n)] + [[1.0]])  # (P,)
    qp = np.zeros((len(rows), 2, P, full.nq))
    qv = np.zeros((len(rows), 2, P, full.nv))
    for a, i in enumerate(rows):
        for j in range(2):
            for c in range(P):
                qp[a, j, c], qv[a, j, c] = to_full_state(full, to_joints, lib.q[i, j, :, c],
                                                         lib.v[i, j, :, c])  # fmt: skip
    dur = np.asarray(lib.durations, float)[rows]
    u = np.moveaxis(np.asarray(lib.u, float)[rows], 2, 3)  # (k, 2, P, nu)
    if u.shape[-1] != full.nu:
        raise ValueError(f"tracking_inputs: the library has {u.shape[-1]} torques per stage "
                         f"point, the full model {full.nu} actuators")  # fmt: skip
    return {"ref_t": dur[:, :, None] * frac, "ref_qpos": qp, "ref_qvel": qv, "ref_u": u}


# ------------------------------------------------------------------ verdict (pure numpy)
def end_cells(end: dict, inputs: dict, partitions) -> tuple[np.ndarray, np.ndarray]:
    """(sagittal, lateral) table cells (k,) of the end-apex records: the CoM relative to the
    new stance foot's capsule centre, turned into the new stance frame as the candidates'
    end keyframes are (``bttamp.trajopt._candidates.make_candidates``: world lateral =
    -stance_sign(f) x the table's lateral state, f = ``inputs["index"][:, 2]`` the start
    stance), then ``bttamp.templates.cell_of`` of the table partitions ``(sag, lat)``
    (``CandidateSpec.partitions()``). NaN records give cell -1."""
    import jax
    import jax.numpy as jnp

    from bttamp.templates import cell_of

    sag, lat = partitions
    cell_of = jax.jit(cell_of)  # one small compile instead of many eager ops
    f = {k: np.asarray(v, float) for k, v in end.items() if k in ("com", "com_vel", "stance_foot")}
    pos = f["com"][:, :2] - f["stance_foot"][:, :2]
    vel = f["com_vel"][:, :2]
    si = np.where(np.asarray(inputs["index"])[:, 2] == 1, 1.0, -1.0)  # stance_sign(f)
    bad = ~(np.isfinite(pos).all(1) & np.isfinite(vel).all(1))
    pos, vel = np.nan_to_num(pos), np.nan_to_num(vel)
    cs = np.asarray(cell_of(sag, jnp.asarray(pos[:, 0]), jnp.asarray(vel[:, 0])))
    cl = np.asarray(cell_of(lat, jnp.asarray(-si * pos[:, 1]), jnp.asarray(-si * vel[:, 1])))
    return np.where(bad, -1, cs), np.where(bad, -1, cl)


def track_verdict(end: dict, inputs: dict, config: TrackConfig | None = None,
                  partitions=None) -> dict:  # fmt: skip
    """Per primitive, whether the walking controller tracked it (module docstring, step 3).

    Args:
      end: arrays at each primitive's end time, leading axis k: ``fallen`` (bool, sticky),
        ``ok`` (bool: finite, not frozen), ``step_count`` (int), ``stance`` (0/1),
        ``td_pos`` (k, 3) m first touch-down point, ``com`` (k, 3) m, ``com_vel`` (k, 3) m/s,
        ``stance_foot`` (k, 3) m capsule centre of the stance foot.
      inputs: ``tracking_inputs`` (``stance``, ``target``; the end apex reference is
        ``end_com`` - ``target`` and ``end_com_vel`` where present - the primitive's own end
        state on the full model -, else the keyframe's ``end_pos``, ``end_vel``).

      partitions: optional (sag, lat) table partitions (``CandidateSpec.partitions()``) with
        ``inputs["index"]`` (k, 7) the table index (cs, cl, f, ns, nl, l, w) of each row:
        adds ``end_cell`` (k, 2) and ``end_cell_ok`` (the end apex in (ns, nl),
        ``end_cells``); needed by ``end_test="cell"``.

    Returns ``{"tracked": (k,) bool, "reason": (k,) str, "foot_err": m, "pos_err": (k, 2) m,
    "vel_err": (k, 2) m/s}``; ``reason`` names the first failed test ("" when tracked).
    With ``config.end_test="cell"`` the two end-apex margin tests are replaced by one,
    "end apex off its table cell".
    """
    c = TrackConfig() if config is None else config
    if c.end_test == "cell" and (partitions is None or "index" not in inputs):
        raise ValueError("track_verdict: TrackConfig.end_test='cell' needs partitions and "
                         "inputs['index'] (tracking_inputs writes it)")  # fmt: skip
    f = {k: np.asarray(v) for k, v in end.items()}
    swing = 1 - np.asarray(inputs["stance"])
    foot_err = np.linalg.norm(f["td_pos"][:, :2] - np.asarray(inputs["target"])[:, :2], axis=1)
    if "end_com" in inputs:  # the primitive's own end apex on the full model (same CoM)
        ref_pos = np.asarray(inputs["end_com"])[:, :2] - np.asarray(inputs["target"])[:, :2]
        ref_vel = np.asarray(inputs["end_com_vel"])[:, :2]
    else:  # the keyframe parameters (the rigid TO model's CoM: ~5 mm, ~0.02 m/s apart)
        ref_pos, ref_vel = np.asarray(inputs["end_pos"]), np.asarray(inputs["end_vel"])
    pos_err = f["com"][:, :2] - f["stance_foot"][:, :2] - ref_pos
    vel_err = f["com_vel"][:, :2] - ref_vel
    tests = [
        ("fell", ~f["fallen"].astype(bool)),
        ("diverged", f["ok"].astype(bool)),
        ("no single touch-down", (f["step_count"] == 1) & (f["stance"] == swing)),
        ("touch-down off target", foot_err <= c.foot_tol),
    ]
    extra = {}
    if partitions is not None and "index" in inputs:
        cs, cl = end_cells(end, inputs, partitions)
        index = np.asarray(inputs["index"])
        extra = {"end_cell": np.stack([cs, cl], 1),
                 "end_cell_ok": (cs == index[:, 3]) & (cl == index[:, 4])}  # fmt: skip
    if c.end_test == "cell":
        tests.append(("end apex off its table cell", extra["end_cell_ok"]))
    else:
        tests += [
            ("end CoM position off the cell", np.all(np.abs(pos_err) <= np.asarray(c.pos_tol), 1)),
            ("end CoM velocity off the cell", np.all(np.abs(vel_err) <= np.asarray(c.vel_tol), 1)),
        ]
    tracked = np.ones(len(foot_err), bool)
    reason = np.full(len(foot_err), "", dtype=object)
    for name, ok in tests:
        reason[tracked & ~ok] = name
        tracked &= ok
    return {"tracked": tracked, "reason": reason.astype(str), "foot_err": foot_err,
            "pos_err": pos_err, "vel_err": vel_err, **extra}  # fmt: skip


# ------------------------------------------------------------------ MJX stage
def track_primitives(
    inputs: dict, env=None, walking=None, batch: int = 0, match_height: bool = True,
    start_phase=0.5, hip_offset=0.0,
) -> dict:  # fmt: skip
    """Tracks every primitive of ``inputs`` in batched MJX; returns the ``end`` dict of
    ``track_verdict`` (numpy, leading axis k) at the tracked step's apex, plus the same
    records at the primitive's end time T0 + T1 under ``t_`` keys.

    Records (each a dict of ``track_verdict``'s keys plus ``time`` s, ``last_td`` (k, 3) m the
    latest touch-down point, ``pitch`` rad pelvis pitch, ``td_time`` s of the first touch-down,
    ``td_com`` / ``td_com_vel`` the CoM there, NaN before it):
      - apex (unprefixed keys): the first tick T1 after the first touch-down (the new step's
        phase 0.5: the controller's own apex, whatever its touch-down timing);
      - fixed time (``t_`` keys): the primitive's end time T0 + T1;
      - crossing (``x_`` keys): the first tick after the first touch-down at which the CoM
        is as far past the new stance foot (sagittal) as at the primitive's end apex (the
        keyframe as a phase-space event, thesis eq. 3.4: the apex is where the CoM is over
        the foot placement); the initial record (step_count 0) if it never gets there.

    Start (``start_phase`` s0, scalar or (k,); module docstring): the swing foot w is at step
    phase s0 of a step of duration T0 / (1 - s0), so the planned touch-down is T0 later; the
    swing curve's lift-off point and clearance are the ones that put its reference
    (``bttamp.control.swing_reference``) at the primitive's apex swing-foot point at s0. With
    s0 = 0 (session 3) the swing starts afresh from the apex foot point with the gait's
    clearance, at zero reference velocity.

    Two controllers of ``bttamp.control.make_walking_controller`` share the state: until the
    first touch-down, one with its footstep frozen (``freeze_phase = 0``) whose target is the
    primitive's; after it, the unmodified one (ALIP footstep for the next swing of s,
    commanded the end keyframe's velocity), of period 2 T1: domain 2 ends at the apex,
    half of the next step.

    Args:
      inputs: ``tracking_inputs`` (e.g. loaded from its npz).
      env: a ``bttamp.sim.CassieEnv`` (default: its default config, 2 kHz control).
      walking: base ``bttamp.control.WalkingConfig`` (default: PD law).
      batch: primitives per vmapped call (0: all at once).
      match_height: the controller's ``hip_height`` and ``com_height`` are the primitive's at
        its start (stance hip and CoM above the stance foot) instead of the walking gait's
        0.87 / 0.85 m (the TO apex keeps the CoM at 0.89 m: crouching to 0.87 m hip height
        would turn height into forward speed).
      start_phase: s0 in [0, 0.9].
      hip_offset: m, scalar or (k,), added to the controller's ``hip_height`` (the stance
        leg's target, read on the motor side: the loaded springs shorten the real leg).
    """
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from bttamp.control import (
        WalkCommand,
        WalkingConfig,
        cassie_kinematics,
        make_walking_controller,
        swing_reference,
    )
    from bttamp.sim.cassie import CassieEnv

    env = CassieEnv() if env is None else env
    base = WalkingConfig() if walking is None else walking
    dt = env.dt
    k = len(inputs["row"])
    T = np.asarray(inputs["durations"], float)
    s0 = np.broadcast_to(np.asarray(start_phase, float), (k,)).copy()
    dh = np.broadcast_to(np.asarray(hip_offset, float), (k,)).copy()
    if np.any((s0 < 0) | (s0 > 0.9)):
        raise ValueError(f"track_primitives: start_phase must be in [0, 0.9], got {start_phase}")
    # latest end: touch-down at max_phase at the latest, then T1 to the apex
    late = (base.max_phase - s0) / (1 - s0) * T[:, 0] + T[:, 1]
    n_ticks = int(np.ceil(max(late.max(), T.sum(axis=1).max()) / dt)) + 2
    end_tick = np.round(T.sum(axis=1) / dt).astype(np.int32)
    if "end_com" in inputs:  # sagittal end-apex CoM offset from the new stance foot, m
        ref_x = np.asarray(inputs["end_com"])[:, 0] - np.asarray(inputs["target"])[:, 0]
    else:
        ref_x = np.asarray(inputs["end_pos"])[:, 0]
    state0 = env.reset(jax.random.PRNGKey(0))
    idx = make_walking_controller(env.mj_model, env.sys, base, dt).indices
    scale = base.swing_phase_scale
    zero3 = jnp.zeros(3)

    def one(qpos, qvel, stance, target, durations, end_vel, end_tick, s0, dh, ref_x):
        data = mjx.forward(env.sys, state0.pipeline_state.data.replace(qpos=qpos, qvel=qvel))
        kin = cassie_kinematics(idx, data)
        foot_z = kin.foot_pos[stance, 2]
        foot = kin.foot_pos[1 - stance]
        # swing curve through the apex foot point at phase s0: pos = a + b (target - a) + h c
        c = s0 * scale
        b = swing_reference(zero3, jnp.ones(3), c, 1.0, 0.0, 0.0).pos[0]
        h = swing_reference(zero3, zero3, c, 1.0, 1.0, 0.0).pos[2]
        lift_xy = (foot[:2] - b * target[:2]) / (1.0 - b)
        mid = s0 > 0
        clear = jnp.where(mid, (foot[2] - target[2]) / jnp.maximum(h, 1e-6), base.swing_clearance)
        lift = jnp.where(mid, jnp.concatenate([lift_xy, target[2:]]), foot)
        duration = durations[0] / (1.0 - s0)
        cfg = dataclasses.replace(
            base,
            step_period=2.0 * durations[1],
            step_period_slope=0.0,  # T is the primitive's, not speed-scheduled
            hip_height=dh + (kin.hip_pos[stance, 2] - foot_z if match_height else base.hip_height),
            com_height=kin.com[2] - foot_z if match_height else base.com_height,
            swing_clearance=clear,
        )
        follow = make_walking_controller(
            env.mj_model, env.sys, dataclasses.replace(cfg, freeze_phase=0.0), dt
        )
        free = make_walking_controller(env.mj_model, env.sys, cfg, dt)
        sim = state0.pipeline_state.replace(data=data)
        ws = follow.init(data, 0)._replace(
            stance=stance, duration=duration, t_step=s0 * duration, target=target,
            swing_start=lift,
        )  # fmt: skip
        cmd = WalkCommand(velocity=end_vel.astype(jnp.float32), heading=jnp.zeros(()))
        st = state0.replace(pipeline_state=sim)
        nan3 = jnp.full(3, jnp.nan, jnp.float32)

        def record(st, ws, td):
            d = st.pipeline_state.data
            kin = cassie_kinematics(idx, d)
            w, x, y, z = d.qpos[3], d.qpos[4], d.qpos[5], d.qpos[6]
            pitch = jnp.arcsin(jnp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
            return dict(
                fallen=st.pipeline_state.health.fallen, ok=~st.pipeline_state.health.frozen,
                step_count=ws.step_count, stance=ws.stance, td_pos=td["pos"], com=kin.com,
                com_vel=kin.com_vel, stance_foot=kin.foot_pos[ws.stance],
                time=st.pipeline_state.time, last_td=ws.td_pos, pitch=pitch,
                td_time=td["time"], td_com=td["com"], td_com_vel=td["com_vel"],
            )  # fmt: skip

        def tick(carry, t):
            st, ws, td, rec, rec_t, rec_x, taken, taken_x = carry
            d = st.pipeline_state.data
            u1, ws1 = follow.step(ws, d, cmd)
            u2, ws2 = free.step(ws, d, cmd)
            before = ws.step_count == 0
            u = jnp.where(before, u1, u2)
            ws = jax.tree.map(lambda a, b: jnp.where(before, a, b), ws1, ws2)
            kin = cassie_kinematics(idx, d)
            first = before & (ws.step_count == 1)
            now_td = dict(pos=ws.td_pos, time=st.pipeline_state.time, com=kin.com,
                          com_vel=kin.com_vel)  # fmt: skip
            td = jax.tree.map(lambda a, b: jnp.where(first, a, b), now_td, td)
            st = env.step(st, u)
            now = record(st, ws, td)
            rec_t = jax.tree.map(lambda a, b: jnp.where(t + 1 == end_tick, a, b), now, rec_t)
            apex = (ws.step_count == 1) & (ws.t_step >= durations[1] - 0.5 * dt) & ~taken
            rec = jax.tree.map(lambda a, b: jnp.where(apex, a, b), now, rec)
            rel = now["com"][0] - now["stance_foot"][0]  # sagittal CoM over the new foot
            cross = (ws.step_count == 1) & (rel >= ref_x) & ~taken_x
            rec_x = jax.tree.map(lambda a, b: jnp.where(cross, a, b), now, rec_x)
            return (st, ws, td, rec, rec_t, rec_x, taken | apex, taken_x | cross), None

        td0 = dict(pos=nan3, time=jnp.full((), jnp.nan, jnp.float32), com=nan3, com_vel=nan3)
        rec0 = record(st, ws, td0)
        no = jnp.zeros((), bool)
        carry = (st, ws, td0, rec0, rec0, rec0, no, no)
        (_, _, _, rec, rec_t, rec_x, _, _), _ = jax.lax.scan(tick, carry, jnp.arange(n_ticks))
        return rec, rec_t, rec_x

    run = jax.jit(jax.vmap(one))
    args = (inputs["qpos"], inputs["qvel"], inputs["stance"], inputs["target"], T,
            inputs["end_vel"], end_tick, s0, dh, ref_x)  # fmt: skip
    args = [jnp.asarray(a, jnp.int32 if np.asarray(a).dtype.kind == "i" else jnp.float32)
            for a in args]  # fmt: skip
    size = k if batch <= 0 else batch
    parts = []
    for s in range(0, k, size):
        sl = [a[s : s + size] for a in args]
        n = sl[0].shape[0]
        if n < size:  # pad the last batch (one compile)
            sl = [jnp.concatenate([a, jnp.repeat(a[-1:], size - n, 0)]) for a in sl]
        rec, rec_t, rec_x = run(*sl)
        out = {key: np.asarray(v)[:n] for key, v in rec.items()}
        out.update({f"t_{key}": np.asarray(v)[:n] for key, v in rec_t.items()})
        out.update({f"x_{key}": np.asarray(v)[:n] for key, v in rec_x.items()})
        parts.append(out)
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


# ------------------------------------------------------------------ direct (primitive) stage
def primitive_references(inputs: dict, env, kinematics: str = "mjx"):
    """The batch of ``bttamp.control.PrimitiveReference`` (leading axis k) of ``inputs``'
    ``ref_`` stage points: outputs and rates of eq. 3.8 on each domain's stance leg (one
    jitted, vmapped evaluation; kinematics only, no physics). ``kinematics``: "mjx" (in the
    jitted function; ~12 CPU s of compile here) or "c" (C ``mj_forward`` per stage point on
    the host, then only the outputs are compiled: cheap for a few primitives)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from bttamp.control import PrimitiveReference, cassie_indices, primitive_outputs

    if "ref_qpos" not in inputs:
        raise ValueError("primitive_references: the inputs have no ref_ keys; regenerate them "
                         "with tracking_inputs(..., reference=True)")  # fmt: skip
    idx = cassie_indices(env.mj_model)
    data0 = mjx.make_data(env.sys)
    one = lambda q, v, st: primitive_outputs(idx, env.sys, data0, q, v, st)  # noqa: E731
    knots = jax.vmap(jax.vmap(jax.vmap(one, (0, 0, None)), (0, 0, 0)))  # (k, 2, P)

    stance = jnp.asarray(inputs["stance"], jnp.int32)
    dom_st = jnp.stack([stance, 1 - stance], axis=1)  # (k, 2) stance leg per domain
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    if kinematics == "c":
        from bttamp.control import outputs_of_data

        m, d = env.mj_model, mujoco.MjData(env.mj_model)
        shape = np.asarray(inputs["ref_qpos"]).shape[:3]  # (k, 2, P)
        datas = []
        for q, v in zip(np.reshape(inputs["ref_qpos"], (-1, m.nq)),
                        np.reshape(inputs["ref_qvel"], (-1, m.nv)), strict=True):  # fmt: skip
            d.qpos[:], d.qvel[:] = q, v
            mujoco.mj_forward(m, d)
            datas.append(mjx.put_data(m, d))
        batch = jax.tree.map(lambda *a: jnp.stack(a), *datas)
        st = jnp.broadcast_to(dom_st[:, :, None], shape).reshape(-1)
        flat = jax.jit(jax.vmap(lambda dd, s: outputs_of_data(idx, dd, s)))(batch, st)
        y, dy, x, vx, vy = (jnp.reshape(a, shape + a.shape[1:]).astype(jnp.float32)
                            for a in flat)  # fmt: skip
    elif kinematics == "mjx":
        y, dy, x, vx, vy = jax.jit(knots)(f32(inputs["ref_qpos"]), f32(inputs["ref_qvel"]),
                                          dom_st)  # fmt: skip
    else:
        raise ValueError(f"primitive_references: kinematics must be 'mjx' or 'c', got "
                         f"{kinematics!r}")  # fmt: skip
    return PrimitiveReference(t=f32(inputs["ref_t"]), y=y, dy=dy, u=f32(inputs["ref_u"]),
                              stance=stance, x=x, vx=vx, vy=vy)  # fmt: skip


def _direct_tick(ctl, idx, mx, recompute: bool):
    """One control tick of the primitive controller and what the records need."""
    from mujoco import mjx

    from bttamp.control import cassie_kinematics

    def tick(cs, data, ref):
        if recompute:  # C plant: the MJX quantities the controller reads, from (qpos, qvel)
            data = mjx.crb(mx, mjx.com_vel(mx, mjx.com_pos(mx, mjx.kinematics(mx, data))))
        kin = cassie_kinematics(idx, data)
        ctrl, cs = ctl.step(cs, data, ref)
        return ctrl, cs, kin.com, kin.com_vel, kin.foot_pos

    return tick


def track_direct(
    inputs: dict, env=None, config=None, plant: str = "c", batch: int = 0, extra_time=0.1,
    progress=None, log: bool = False, resume_dir=None, handover: int = 0, walking=None,
) -> dict:  # fmt: skip
    """Tracks every primitive of ``inputs`` with the primitive-tracking controller
    (``bttamp.control.make_primitive_controller``: PD on the Table 3.1 outputs with the
    primitive's own desired outputs over both domains, domain switch at the actual
    touch-down); returns the ``end`` dict of ``track_verdict`` (leading axis k).

    Start: the primitive's first stage point on the full model (``qpos``, ``qvel``), as
    ``track_primitives``. Records as ``track_primitives``': unprefixed at the end apex, the
    first tick T1 after the touch-down (the verdict's); ``t_`` keys at the fixed time
    T0 + T1; plus ``td_time``, ``td_com``, ``td_com_vel`` (NaN without a touch-down),
    ``sat_ticks`` (total saturated motor-ticks up to the apex record). The controller holds
    the primitive's end outputs after the apex (no hand-over to the walking controller:
    the verdict is at the end apex). Every rollout runs the same number of ticks, for the
    longest primitive of ``inputs``: max(T0 max_phase + T1, T0 + T1) + ``extra_time`` s (the
    C plant stops a batch early once every record is taken; the MJX scan has one length, so
    every batch shares one compile).

    Args:
      inputs: ``tracking_inputs`` with ``ref_`` keys.
      env: ``bttamp.sim.CassieEnv`` (its model, control period and fall limits).
      config: ``bttamp.control.PrimitiveConfig`` (default: its defaults).
      plant: ``"c"``: C MuJoCo physics, the jitted controller vmapped over the batch each
        tick on MJX kinematics recomputed from the C states (~20x cheaper than MJX on a CPU);
        ``"mjx"``: ``env.step`` in one jitted, vmapped ``lax.scan`` (the GPU path; one compile
        for every batch, the last one padded).
      batch: primitives per vmapped call (0: all at once).
      progress: optional callable(done_ticks, total_ticks) (C plant) or
        callable(done_primitives, total) after each batch (MJX).
      log: C plant: also per-tick arrays (k, ticks, ...) under ``log_`` keys: ``com``,
        ``com_vel``, ``domain``, ``t_dom``, ``y``, ``y_des`` (outputs and desired, eq. 3.8),
        ``grf`` (k, ticks, 2, 3) world contact force on each foot, N, ``feet`` (k, ticks, 2, 3)
        foot capsule centres (left, right), m.
      handover: C plant: after the end-apex record, hand the robot to the ALIP walking
        controller (``bttamp.control.make_walking_controller``, ``walking`` config, default
        its defaults) for this many more steps; adds ``ho_steps`` (walking touch-downs made,
        int), ``ho_fallen`` (fell or diverged before them) and ``ho_time`` (s walked). The
        hand-over state: the current stance, a fresh swing of the remaining T1 from where
        the swing foot is (the controller's ``init`` with ``duration`` T1), commanded the end
        keyframe's sagittal velocity (``inputs["end_vel"]``; lateral 0: a gait's mean), heading
        0; each further step gets up to
        ``walking.max_phase`` of its period.
      resume_dir: a folder: each batch's records are saved there as ``batch_<first row>.npz``
        (with the rows and the batch size) and a batch already there is loaded, not run
        again (an interrupted run resumes; delete the folder for a new controller config).
    """
    import pathlib

    import jax
    from mujoco import mjx

    from bttamp.control import PrimitiveConfig, make_primitive_controller
    from bttamp.sim.cassie import CassieEnv

    env = CassieEnv() if env is None else env
    cfg = PrimitiveConfig() if config is None else config
    if plant not in ("c", "mjx"):
        raise ValueError(f"track_direct: plant must be 'c' or 'mjx', got {plant!r}")
    T = np.asarray(inputs["durations"], float)
    dt = env.dt
    horizon = np.maximum(T[:, 0] * cfg.max_phase, T[:, 0]) + T[:, 1] + extra_time
    n_ticks = int(np.ceil(horizon.max() / dt)) + 1
    k = len(T)
    size = k if batch <= 0 else batch
    folder = None if resume_dir is None else pathlib.Path(resume_dir)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    refs = ctl = run = None
    parts = []
    for s in range(0, k, size):
        rows = np.arange(s, min(s + size, k))
        path = None if folder is None else folder / f"batch_{s:05d}.npz"
        if path is not None and path.exists():
            with np.load(path) as z:
                if int(z["batch_size"]) != size or not np.array_equal(z["rows"], rows):
                    raise ValueError(f"track_direct: {path} holds another batching (size "
                                     f"{int(z['batch_size'])}, not {size}); use a new "
                                     "resume_dir")  # fmt: skip
                parts.append({key[4:]: z[key] for key in z.files if key.startswith("rec_")})
            continue
        if refs is None:  # built on the first batch that runs (none when all are resumed)
            refs = primitive_references(inputs, env)
            ctl = make_primitive_controller(env.mj_model, env.sys, cfg, env.dt)
            run = _direct_c if plant == "c" else _direct_mjx(env, ctl, n_ticks)
        pad = np.concatenate([rows, np.repeat(rows[-1:], size - len(rows))])
        ref = jax.tree.map(lambda a, p=pad: a[p], refs)
        sub = {key: np.asarray(inputs[key])[pad] for key in ("qpos", "qvel")}
        if plant == "c":
            ho = None
            if handover:
                from bttamp.control import WalkingConfig

                wc = WalkingConfig() if walking is None else walking
                v = np.asarray(inputs["end_vel"], float)[pad] * [1.0, 0.0]  # a gait's mean vy: 0
                ho = (handover, wc, v)
            out = run(env, ctl, ref, sub, T[pad], n_ticks, progress, log, ho)
        else:
            out = run(sub, ref, T[pad])
            if progress is not None:
                progress(int(rows[-1]) + 1, k)
        part = {key: np.asarray(v)[: len(rows)] for key, v in out.items()}
        if path is not None:
            np.savez(path, rows=rows, batch_size=size,
                     **{f"rec_{key}": v for key, v in part.items()})  # fmt: skip
        parts.append(part)
    del mjx
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


_REC = ("fallen", "ok", "step_count", "stance", "td_pos", "com", "com_vel", "stance_foot",
        "time", "td_time", "td_com", "td_com_vel", "sat_ticks")  # fmt: skip


def _direct_c(env, ctl, ref, sub, T, n_ticks, progress, log, handover=None) -> dict:
    """C MuJoCo plant (``track_direct``'s ``plant="c"``); ``handover``: None or (steps,
    WalkingConfig, (b, 2) commanded velocities)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    m, cfg = env.mj_model, env.config
    b = len(T)
    tick = _direct_tick(ctl, ctl.indices, env.sys, recompute=True)
    data0 = mjx.make_data(env.sys)
    if handover is not None:
        from bttamp.control import WalkCommand, make_walking_controller

        n_ho, wcfg, v_cmd = handover
        walk = make_walking_controller(m, env.sys, wcfg, env.dt)
        mx = env.sys

        def full(qpos, qvel):
            d = data0.replace(qpos=qpos, qvel=qvel)
            return mjx.crb(mx, mjx.com_vel(mx, mjx.com_pos(mx, mjx.kinematics(mx, d))))

        def w_init(qpos, qvel, stance, t_left):
            d = full(qpos, qvel)
            return walk.init(d, stance)._replace(duration=t_left)

        def w_tick(ws, qpos, qvel, v):
            cmd = WalkCommand(velocity=v, heading=jnp.zeros(()))
            return walk.step(ws, full(qpos, qvel), cmd)

        w_init, w_tick = jax.jit(jax.vmap(w_init)), jax.jit(jax.vmap(w_tick))
        v_cmd = jnp.asarray(v_cmd, jnp.float32)
        ws = None
        ho_on, ho_done = np.zeros(b, bool), np.zeros(b, bool)
        ho_start, ho_steps = np.full(b, np.nan), np.zeros(b, int)
        ho_fallen = np.zeros(b, bool)
        ho_limit = n_ho * wcfg.max_phase * 0.5  # s: each step at most max_phase x 0.5 s
        n_ticks += int(np.ceil(ho_limit / env.dt))
    else:
        ho_on = ho_done = np.zeros(b, bool)

    def vtick(cs, qpos, qvel, ref):
        return tick(cs, data0.replace(qpos=qpos, qvel=qvel), ref)

    vtick = jax.jit(jax.vmap(vtick))
    cs = jax.jit(jax.vmap(ctl.init))(ref)
    ds = []
    for i in range(b):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = sub["qpos"][i], sub["qvel"][i]
        mujoco.mj_forward(m, d)
        ds.append(d)
    pelvis = int(ctl.indices.pelvis_body)
    nan3 = np.full((b, 3), np.nan)
    rec = {key: np.zeros(b) for key in ("fallen", "ok", "step_count", "stance", "time",
                                          "td_time", "sat_ticks")}  # fmt: skip
    rec.update(td_pos=nan3.copy(), com=nan3.copy(), com_vel=nan3.copy(),
               stance_foot=nan3.copy(), td_com=nan3.copy(), td_com_vel=nan3.copy())  # fmt: skip
    rec["td_time"][:] = np.nan
    rec_t = {key: v.copy() for key, v in rec.items()}
    taken, taken_t = np.zeros(b, bool), np.zeros(b, bool)
    fallen, ok = np.zeros(b, bool), np.ones(b, bool)
    td = {"time": np.full(b, np.nan), "com": nan3.copy(), "com_vel": nan3.copy()}
    end_tick = np.round(T.sum(axis=1) / env.dt).astype(int)
    lo, hi = m.actuator_ctrlrange.T
    trace = {key: [] for key in ("com", "com_vel", "domain", "t_dom", "y", "y_des", "grf",
                                 "feet")}  # fmt: skip
    foot_geoms = [np.flatnonzero(m.geom_bodyid == bf) for bf in ctl.indices.foot_body]
    for t in range(n_ticks):
        qpos = jnp.asarray(np.stack([d.qpos for d in ds]), jnp.float32)
        qvel = jnp.asarray(np.stack([d.qvel for d in ds]), jnp.float32)
        ctrl, cs, com, com_vel, feet = vtick(cs, qpos, qvel, ref)
        ctrl, com, com_vel, feet = (np.asarray(a, float) for a in (ctrl, com, com_vel, feet))
        st = np.asarray(cs.stance)
        count = np.asarray(cs.step_count)
        first = (count == 1) & np.isnan(td["time"])
        td["time"][first] = t * env.dt
        td["com"][first], td["com_vel"][first] = com[first], com_vel[first]
        now = dict(fallen=fallen.copy(), ok=ok.copy(), step_count=count, stance=st,
                   td_pos=np.asarray(cs.td_pos, float), com=com, com_vel=com_vel,
                   stance_foot=feet[np.arange(b), st], time=np.full(b, t * env.dt),
                   td_time=td["time"].copy(), td_com=td["com"].copy(),
                   td_com_vel=td["com_vel"].copy(),
                   sat_ticks=np.asarray(cs.sat_count).sum(axis=1))  # fmt: skip
        apex = (count == 1) & (np.asarray(cs.t_dom) >= T[:, 1] - 0.5 * env.dt) & ~taken
        apex |= (fallen | ~ok) & ~taken  # a fall ends the rollout: its record is the fall
        at_t = (t == end_tick) & ~taken_t
        for key, v in now.items():
            rec[key][apex], rec_t[key][at_t] = v[apex], v[at_t]
        taken |= apex
        if log:
            for key, v in (
                ("com", com),
                ("com_vel", com_vel),
                ("domain", cs.domain),
                ("t_dom", cs.t_dom),
                ("y", cs.outputs),
                ("y_des", cs.outputs_des),
                ("feet", feet),
            ):
                trace[key].append(np.asarray(v))  # fmt: skip
            trace["grf"].append(np.stack([_foot_forces(m, d, foot_geoms) for d in ds]))
        taken_t |= at_t | ((fallen | ~ok) & ~taken_t)
        if handover is not None:  # the ALIP walking controller after the end apex
            new = taken & ~ho_on & ~fallen & ok & (count == 1)
            if new.any():
                w0 = w_init(qpos, qvel, jnp.asarray(st, jnp.int32),
                            jnp.asarray(np.asarray(T[:, 1], np.float32)))  # fmt: skip
                ws = w0 if ws is None else _masked(jnp.asarray(new), w0, ws)
                ho_start[new] = t * env.dt
                ho_on |= new
            ho_done |= taken & ~ho_on  # fell or never stepped: nothing to hand over
            if (ho_on & ~ho_done).any():
                wctrl, ws = w_tick(ws, qpos, qvel, v_cmd)
                ctrl = np.where(ho_on[:, None], np.asarray(wctrl, float), ctrl)
                ho_steps = np.asarray(ws.step_count)
                ho_fallen |= ho_on & ~ho_done & (fallen | ~ok)
                late = t * env.dt - ho_start > ho_limit
                ho_done |= ho_on & ((ho_steps >= n_ho) | fallen | ~ok | late)
        if taken.all() and taken_t.all() and (handover is None or ho_done.all()):
            break
        for i, d in enumerate(ds):
            busy = handover is not None and ho_on[i] and not ho_done[i]
            if fallen[i] or not ok[i] or (taken[i] and taken_t[i] and not busy):
                continue
            d.ctrl[:] = np.clip(ctrl[i], lo, hi)
            mujoco.mj_step(m, d, nstep=env.substeps)
            if not np.isfinite(d.qpos).all():
                ok[i] = False
                continue
            up = d.xmat[pelvis].reshape(3, 3)[2, 2]
            fallen[i] = d.qpos[2] < cfg.min_pelvis_height or up < np.cos(cfg.max_tilt)
        if progress is not None and t % 200 == 0:
            progress(t, n_ticks)
    out = {key: rec[key] for key in _REC}
    out.update({f"t_{key}": rec_t[key] for key in _REC})
    if handover is not None:
        ho_fallen |= ho_on & (fallen | ~ok)
        out.update(ho_steps=np.where(ho_on, ho_steps, 0), ho_fallen=ho_fallen,
                   ho_time=np.where(ho_on, (t * env.dt) - ho_start, 0.0))  # fmt: skip
    if log:
        out.update({f"log_{key}": np.moveaxis(np.asarray(v), 0, 1) for key, v in trace.items()})
    for key in ("fallen", "ok"):
        out[key], out[f"t_{key}"] = out[key].astype(bool), out[f"t_{key}"].astype(bool)
    for key in ("step_count", "stance"):
        out[key], out[f"t_{key}"] = out[key].astype(int), out[f"t_{key}"].astype(int)
    return out


def _masked(mask, a, b):
    """Per-robot select of two batched pytrees (leading axis: robots)."""
    import jax
    import jax.numpy as jnp

    return jax.tree.map(lambda x, y: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), x, y),
                        a, b)  # fmt: skip


def _foot_forces(m: mujoco.MjModel, d: mujoco.MjData, feet) -> np.ndarray:
    """(2, 3) world contact force on each foot (left, right), N."""
    out, f6 = np.zeros((2, 3)), np.zeros(6)
    for j in range(d.ncon):
        con = d.contact[j]
        for leg, geoms in enumerate(feet):
            sign = 1.0 if con.geom2 in geoms else -1.0 if con.geom1 in geoms else 0.0
            if sign:
                mujoco.mj_contactForce(m, d, j, f6)
                out[leg] += sign * con.frame.reshape(3, 3).T @ f6[:3]
    return out


def _direct_mjx(env, ctl, n_ticks: int):
    """MJX plant (``track_direct``'s ``plant="mjx"``): returns ``run(sub, ref, T) -> records``,
    one jitted, vmapped ``lax.scan`` of ``n_ticks`` ticks (one compile per batch size)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    state0 = env.reset(jax.random.PRNGKey(0))
    tick = _direct_tick(ctl, ctl.indices, env.sys, recompute=False)
    dt = env.dt

    def one(qpos, qvel, ref, end_tick, T1):
        data = mjx.forward(env.sys, state0.pipeline_state.data.replace(qpos=qpos, qvel=qvel))
        st = state0.replace(pipeline_state=state0.pipeline_state.replace(data=data))
        cs = ctl.init(ref)
        nan3 = jnp.full(3, jnp.nan)
        td0 = dict(time=jnp.full((), jnp.nan), com=nan3, com_vel=nan3)

        def record(st, cs, td, com, com_vel, feet):
            h = st.pipeline_state.health
            return dict(fallen=h.fallen, ok=~h.frozen, step_count=cs.step_count,
                        stance=cs.stance, td_pos=cs.td_pos, com=com, com_vel=com_vel,
                        stance_foot=feet[cs.stance], time=st.pipeline_state.time,
                        td_time=td["time"], td_com=td["com"], td_com_vel=td["com_vel"],
                        sat_ticks=cs.sat_count.sum())  # fmt: skip

        def body(carry, t):
            st, cs, td, rec, rec_t, taken, taken_t = carry
            ctrl, cs, com, com_vel, feet = tick(cs, st.pipeline_state.data, ref)
            first = (cs.step_count == 1) & jnp.isnan(td["time"])
            now_td = dict(time=st.pipeline_state.time, com=com, com_vel=com_vel)
            td = jax.tree.map(lambda a, b: jnp.where(first, a, b), now_td, td)
            now = record(st, cs, td, com, com_vel, feet)
            h = st.pipeline_state.health
            bad = h.fallen | h.frozen
            apex = (((cs.step_count == 1) & (cs.t_dom >= T1 - 0.5 * dt)) | bad) & ~taken
            at_t = ((t == end_tick) | bad) & ~taken_t
            rec = jax.tree.map(lambda a, b: jnp.where(apex, a, b), now, rec)
            rec_t = jax.tree.map(lambda a, b: jnp.where(at_t, a, b), now, rec_t)
            st = env.step(st, ctrl)
            return (st, cs, td, rec, rec_t, taken | apex, taken_t | at_t), None

        rec0 = record(st, cs, td0, *tick(cs, data, ref)[2:])
        no = jnp.zeros((), bool)
        carry = (st, cs, td0, rec0, rec0, no, no)
        (_, _, _, rec, rec_t, _, _), _ = jax.lax.scan(body, carry, jnp.arange(n_ticks))
        return rec, rec_t

    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    fn = jax.jit(jax.vmap(one))

    def run(sub, ref, T):
        end_tick = jnp.asarray(np.round(T.sum(axis=1) / dt), jnp.int32)
        rec, rec_t = fn(f32(sub["qpos"]), f32(sub["qvel"]), ref, end_tick, f32(T[:, 1]))
        out = {key: np.asarray(rec[key]) for key in _REC}
        out.update({f"t_{key}": np.asarray(rec_t[key]) for key in _REC})
        return out

    return run
