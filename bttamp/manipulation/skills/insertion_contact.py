"""Contact-state model and classification for connector insertion (thesis §5.5, Fig. 5.5).

A contact state is modelled by kappa = {e_kappa, f_kappa, d_kappa}: ``e`` (6,) binary flags of
the axes (x y z roll pitch yaw of the hole frame) the environment constrains in that state,
``f`` the contact-force threshold that state needs along the insertion axis, and ``d`` the
bottom-out distance. The connector's parameters come from its knowledge-schema entry
(``ElectricalConnector``: ``lock_type`` and ``<insertion>``: ``meet_force``, ``embed_force``,
``embed_depth``, ``search_radius``, ``twist_angle``); ``params_from_entry`` checks them and
names the connector and field at fault.

Classification compares the observation (pressing force along the insertion axis, lateral
wrench, travel of the tip past the estimated mouth) with each state's model:

| state | e_kappa | observed when |
| --- | --- | --- |
| ``FREE`` | 000000 | pressing force < f_meet, travel < ``found_travel`` |
| ``SURFACE`` | 001000 | pressing force >= f_meet (eq. 5.11), travel < ``found_travel`` |
| ``ENTERED`` | 110110 | travel >= ``found_travel``, travel < d_kappa - ``depth_tol`` |
| ``JAMMED`` | 111111 | entered, pressing force >= ``jam_force`` short of d_kappa, or lateral wrench >= ``jam_lateral`` |
| ``BOTTOMED`` | 111110 | depth >= d_kappa - ``depth_tol`` and pressing force >= f_embed |
| ``MISSED`` | 001000 | depth > d_kappa + ``miss_margin``: the plug slid past the port |
| ``LOCKED`` | 111111 | bottomed and the lock verified by the pull test (set by Lock, not by a wrench) |

Functions take ``xp`` (``numpy`` or ``jax.numpy``) so one definition serves the host and a
jitted batch.

Phase parameters (gains, speeds, timeouts, thresholds of the phase policies) are a
``PhaseParams`` carried by ``ConnectorParams.phase``, with documented defaults; a config
overrides them by name (``phase_params``). The pull test's travel limit ``pull_travel`` comes
from the lock's geometry (``pull_travel``: for the BNC bayonet the slot band's width).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from bttamp.manipulation.knowledge import ConnectorType, ElectricalConnector, LockType
from bttamp.manipulation.knowledge import _generated as gen
from bttamp.sim import arm_connectors as ac

__all__ = [
    "BOTTOMED",
    "CONTACT_STATES",
    "ENTERED",
    "FREE",
    "JAMMED",
    "LOCKED",
    "MISSED",
    "SURFACE",
    "ConnectorParams",
    "PhaseParams",
    "classify",
    "connector_entry",
    "connector_entry_xml",
    "contact_model",
    "params_from_entry",
    "phase_params",
    "pull_travel",
]

FREE, SURFACE, ENTERED, JAMMED, BOTTOMED, MISSED, LOCKED = range(7)
CONTACT_STATES = ("FREE", "SURFACE", "ENTERED", "JAMMED", "BOTTOMED", "MISSED", "LOCKED")
_E = {  # e_kappa per state: constrained axes x y z roll pitch yaw
    FREE: (0, 0, 0, 0, 0, 0),
    SURFACE: (0, 0, 1, 0, 0, 0),
    ENTERED: (1, 1, 0, 1, 1, 0),
    JAMMED: (1, 1, 1, 1, 1, 1),
    BOTTOMED: (1, 1, 1, 1, 1, 0),
    MISSED: (0, 0, 1, 0, 0, 0),
    LOCKED: (1, 1, 1, 1, 1, 1),
}
_CATEGORY_TYPE = {"dsub": ConnectorType.DSUB, "iec": ConnectorType.IEC, "bnc": ConnectorType.BNC,
                  "rj45": ConnectorType.ETHERNET, "hdmi": ConnectorType.HDMI}  # fmt: skip
_SIM_LOCK = {"none": LockType.NULL, "tab": LockType.TABBED, "twist": LockType.TWIST}


@dataclasses.dataclass(frozen=True)
class PhaseParams:
    """Parameters of the phase policies (``insertion_phases``), defaults as documented.

    Compliance gains (eq. 5.6, 5.8): kp_pos 1/s stiff pose gain; kp_weak 1/s weak pose hold
    under force control; kf_lin m/(N s), kf_rot rad/(N m s) force gains.
    Meet: meet_speed m/s, meet_timeout s; beside the port (no surface at the mouth): a wall
    search spiral of pitch beside_pitch m, then a step of beside_step m (> wall thickness)
    towards the wall, at most beside_attempts times.
    Search: search_timeout s per search attempt; search_compliant_rot 1: roll and pitch
    compliant while pressing (the plug face aligns with a tilted port face), 0: stiff; dip m of travel past the mouth that pauses the
    pattern, dip_time s longest pause, dip_turns turns of the local circle in a dip; dip_yaw 1: yaw
    compliant in a dip (the lead-in's edges on the hole walls turn the plug into line), 0: stiff;
    search_attempts: Recover + Search + Embed attempts (a miss lifts and resumes the search).
    Recover: recover_lift m above the mouth before re-centring; recover_speed m/s; miss_skip m,
    radius around a miss the resumed pattern skips; miss_shift: after a miss at radius rho from
    the search origin, the origin moves by max(miss_shift rho, miss_skip) away from the miss
    (the tip fell off the far side of a protruding port, so the port lies the other way) and
    the pattern restarts there.
    Embed: embed_rate N/s per N of f_embed (force ramp slope / f_embed); embed_timeout s;
    jam_time s a JAMMED state must last; stall_time s without 0.1 mm progress; embed_attempts
    Embed + Deconflict attempts; the bottom-out is verified by a lateral probe (stricter
    "entered" test: a tip beside a protruding port, e.g. a BNC sleeve slid off the post onto
    the base, reaches the same depth): probe_force N along +-x, +-y for probe_time s each,
    MISSED if the tip moves more than probe_travel m (> clearance 0.2 mm + compliance).
    Deconflict: deconflict_force N wrench taken as zeroed; deconflict_timeout s.
    Lock/Unlock: turn_speed rad/s; turn_block rad of lag that means blocked; lock_press,
    unlock_press, push_press in units of f_embed; tab_force N on the RJ45 tab keypoint.
    PullTest: pull_force N; pull_duration s.
    Extract: extract_speed m/s; extract_force in units of f_embed (force limit: still locked).
    Edge search (``insertion_edge``): edge_speed m/s slide and descent speed; edge_lag s added
    to the last supported position along the slide (sensing lag; >= 0); edge_block N lateral
    force along the slide that means the hole's far wall blocks it; edge_travel m of free
    slide past the loss of contact and edge_drop m of sinking below the top (more than a
    tilted top's step between walls) that mean the port's outer edge; edge_fine m radius of
    the fine spiral around the located port; edge_passes relocating passes; edge_inset m the
    x slide rides inside the top's +y edge; edge_probe s per lead-in probe; edge_yaw_gain
    yaw force-gain factor against a wall; edge_rest m/s below which the tip is at rest (a wall
    holds it: only then does yaw yield, a sliding plug would be turned by a tilted top's
    friction); edge_yaw_rest rad/s: a y probe lasts (up to 4 edge_probe) until the yaw turns
    slower than this; edge_settle s of pressing before the yaw sweep; edge_sweep rad and
    edge_sweep_rate rad/s the sweep's triangle amplitude and rate; edge_sweep_xy 1: x, y
    compliant during the sweep, 0: held at the probes' centre; edge_move_speed m/s of the
    straight moves between slides.
    Embed yaw wiggle and tilt bound: after wiggle_after s without progress the yaw follows
    embed_wiggle sin(2 pi wiggle_freq t) rad about the start (0: off), keeping the yaw where
    progress resumed; roll and pitch compliance saturates at embed_tilt rad from the start.
    speed_limit m/s: linear TCP speed limit of the bench (``run_trial``).
    """

    kp_pos: float = 15.0
    kp_weak: float = 0.3
    kf_lin: float = 0.002
    kf_rot: float = 2.0
    meet_speed: float = 0.01
    meet_timeout: float = 10.0
    beside_pitch: float = 2e-3
    beside_step: float = 5e-3
    beside_attempts: int = 3
    search_timeout: float = 60.0
    search_compliant_rot: int = 0
    dip: float = 1.5e-4
    dip_time: float = 0.6
    dip_turns: float = 2.0
    dip_yaw: int = 1
    search_attempts: int = 8
    recover_lift: float = 2e-3
    recover_speed: float = 0.03
    miss_skip: float = 3e-3
    miss_shift: float = 0.5
    embed_rate: float = 2.0
    embed_timeout: float = 6.0
    embed_tilt: float = 0.026
    embed_wiggle: float = 0.0209
    wiggle_after: float = 0.25
    wiggle_freq: float = 1.0
    jam_time: float = 0.1
    stall_time: float = 1.5
    embed_attempts: int = 3
    probe_force: float = 4.0
    probe_time: float = 0.2
    probe_travel: float = 0.6e-3
    deconflict_force: float = 1.0
    deconflict_timeout: float = 2.0
    turn_speed: float = 1.5
    turn_block: float = 0.3
    lock_press: float = 0.5
    unlock_press: float = 0.3
    push_press: float = 1.5
    tab_force: float = 3.0
    pull_force: float = 10.0
    pull_duration: float = 0.5
    extract_speed: float = 0.01
    extract_force: float = 3.0
    edge_speed: float = 0.04
    edge_lag: float = 0.012
    edge_block: float = 3.0
    edge_travel: float = 1.0e-3
    edge_drop: float = 2.0e-3
    edge_fine: float = 1.5e-3
    edge_passes: int = 3
    edge_inset: float = 5e-4
    edge_probe: float = 0.08
    edge_yaw_gain: float = 3.0
    edge_move_speed: float = 0.1
    speed_limit: float = 0.1
    edge_rest: float = 5e-3
    edge_settle: float = 0.1
    edge_sweep: float = 0.0209
    edge_sweep_rate: float = 0.1
    edge_sweep_xy: int = 0
    edge_yaw_rest: float = 0.005

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("search_compliant_rot", "dip_yaw", "edge_sweep_xy") and v in (0, 1):
                continue
            if (
                f.name in ("edge_lag", "embed_wiggle")
                and isinstance(v, (int, float))
                and 0 <= v < 1
            ):
                continue
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"PhaseParams.{f.name} = {v!r}, expected a finite number > 0")


def phase_params(overrides=None) -> PhaseParams:
    """``PhaseParams`` with ``overrides`` (a mapping name -> value, or a ``PhaseParams``).

    Raises:
      ValueError: an unknown name (the message lists the known ones) or a bad value.
    """
    if overrides is None:
        return PhaseParams()
    if isinstance(overrides, PhaseParams):
        return overrides
    known = {f.name for f in dataclasses.fields(PhaseParams)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ValueError(f"phase_params: unknown phase parameter(s) {bad}; known: {sorted(known)}")
    return PhaseParams(**overrides)


def pull_travel(g: ac.ConnectorGeometry) -> float:
    """m, the pull test's travel limit for connector ``g``, from its lock geometry.

    BNC bayonet: a locked sleeve can travel its axial play (slot band width minus lug
    diameter, 2 c + 0.4 mm) before the band's edge bears on the lug, and not beyond the band
    width (play + lug diameter) without the sleeve passing through the lug; the limit is the
    band width. Other locks (RJ45 catch behind its 2 mm lips, friction fits): the lip depth
    2 mm. An unlocked plug pulls out by the whole engagement (>= 6 mm).
    """
    if g.category == "bnc":
        rl, _, _ = ac._bnc_lug(g)
        return 2 * rl + 2 * g.clearance + 4e-4  # band1 - band0 of arm_connectors._bnc_plug
    return 2e-3


class ConnectorParams(NamedTuple):
    """Insertion parameters of one connector (schema entry plus derived thresholds).

    name: str connector instance name; lock: ``LockType``.
    meet_force: N, f_meet of eq. 5.11 (pressing force that ends the meet).
    embed_force: N, f_kappa of the bottomed state.
    embed_depth: m, d_kappa, bottom-out distance past the mouth.
    search_radius: m, largest search radius.
    twist_angle: rad, lock rotation (twist: < pi; screw: multi-turn, > 2 pi; else 0).
    jam_force: N, pressing force short of d_kappa taken as jamming (2.5 f_embed).
    jam_lateral: N, lateral force taken as jamming (1.5 f_embed).
    found_travel: m, travel past the mouth that shows the tip entered (0.1 d_kappa, at least
      0.3 mm): on the mounting face the tip cannot pass the mouth.
    depth_tol: m, depth tolerance of the bottom-out (0.1 d_kappa, at most 1 mm).
    miss_margin: m, depth past d_kappa that means the plug missed the port (2 mm).
    pull_travel: m, pull-test travel beyond which the lock is taken as open (``pull_travel``;
      default without geometry 0.15 d_kappa, at least 1 mm).
    phase: ``PhaseParams`` of the phase policies.
    bounds: ``insertion_edge.EdgeBounds`` (plug face and port top extents) or None; the edge
      search needs it.
    """

    name: str
    lock: LockType
    meet_force: float
    embed_force: float
    embed_depth: float
    search_radius: float
    twist_angle: float
    jam_force: float
    jam_lateral: float
    found_travel: float
    depth_tol: float
    miss_margin: float
    pull_travel: float = 1e-3
    phase: PhaseParams = PhaseParams()
    bounds: object = None


def params_from_entry(entry, phase=None, travel: float | None = None,
                      bounds=None) -> ConnectorParams:  # fmt: skip
    """Checks a connector's schema entry and returns its ``ConnectorParams``.

    Args:
      entry: a ``knowledge.ElectricalConnector`` (e.g. ``KnowledgeCell.instances[name]``).
      phase: ``PhaseParams`` or a mapping of overrides (``phase_params``); None: defaults.
      travel: m, pull-test travel limit (``pull_travel(geometry)``); None: 0.15 d_kappa, at
        least 1 mm.
      bounds: ``insertion_edge.edge_bounds(geometry)`` for the edge search, or None.

    Raises:
      TypeError: ``entry`` is not an ElectricalConnector.
      ValueError: a missing or bad field; the message names the connector and the field.
    """
    if not isinstance(entry, ElectricalConnector):
        raise TypeError(f"insertion needs an ElectricalConnector schema entry, got {entry!r}")
    where = f"connector {entry.name!r}"
    ins = entry.insertion
    if ins is None:
        raise ValueError(f"{where}: schema entry has no <insertion> (field 'insertion' with "
                         "meet_force, embed_force, embed_depth, search_radius)")  # fmt: skip
    for field in ("meet_force", "embed_force", "embed_depth", "search_radius"):
        v = getattr(ins, field)
        if v is None or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{where}: insertion field {field!r} = {v!r}, expected > 0")
    if ins.embed_force < ins.meet_force:
        raise ValueError(f"{where}: insertion field 'embed_force' = {ins.embed_force} N is below "
                         f"'meet_force' = {ins.meet_force} N")  # fmt: skip
    lock = LockType(entry.lock_type)
    twist = ins.twist_angle
    if lock == LockType.TWIST and (twist is None or not 0 < twist < math.pi):
        raise ValueError(f"{where}: lock_type 'twist' needs insertion field 'twist_angle' in "
                         f"(0, pi) rad (thesis: alpha_twist < pi), got {twist!r}")  # fmt: skip
    if lock == LockType.SCREW and (twist is None or twist <= 2 * math.pi):
        raise ValueError(f"{where}: lock_type 'screw' needs insertion field 'twist_angle' > "
                         f"2 pi rad (multi-turn), got {twist!r}")  # fmt: skip
    d = ins.embed_depth
    return ConnectorParams(
        name=entry.name,
        lock=lock,
        meet_force=ins.meet_force,
        embed_force=ins.embed_force,
        embed_depth=d,
        search_radius=ins.search_radius,
        twist_angle=float(twist or 0.0) if lock in (LockType.TWIST, LockType.SCREW) else 0.0,
        jam_force=2.5 * ins.embed_force,
        jam_lateral=1.5 * ins.embed_force,
        found_travel=max(0.1 * d, 3e-4),
        depth_tol=min(0.1 * d, 1e-3),
        miss_margin=2e-3,
        pull_travel=max(0.15 * d, 1e-3) if travel is None else float(travel),
        phase=phase_params(phase),
        bounds=bounds,
    )


def diagonal(g: ac.ConnectorGeometry) -> float:
    """m, diagonal of the plug's cross-section (BNC: of the sleeve's bounding square)."""
    if g.category == "bnc":
        return 2 * math.sqrt(2) * (0.5 * g.width + g.clearance + g.wall)
    return math.hypot(g.width, g.height)


def connector_entry(g: ac.ConnectorGeometry, name: str | None = None) -> ElectricalConnector:
    """The knowledge-schema entry of a simulated connector variant.

    Thresholds: meet 4 N, embed 8 N (BNC: 6 N, RJ45: 12 N for the latch cam); depth the
    mouth-to-bottom distance (BNC: sleeve travel over the post); search radius 60 % of the
    diagonal; BNC twist ``arm_connectors.TWIST_ANGLE``.
    """
    depth = g.depth - g.clearance
    embed = {"bnc": 6.0, "rj45": 12.0}.get(g.category, 8.0)
    twist = ac.TWIST_ANGLE if g.lock == "twist" else None
    ins = gen.InsertionParameters(search_radius=0.6 * diagonal(g), meet_force=4.0,
                                  embed_force=embed, embed_depth=depth, twist_angle=twist)  # fmt: skip
    return ElectricalConnector(name=name or g.name.replace(".", "_"), connector_type=_CATEGORY_TYPE[g.category],
                               lock_type=_SIM_LOCK[g.lock], insertion=ins)  # fmt: skip


def connector_entry_xml(entry: ElectricalConnector) -> str:
    """The ``<electrical_connector>`` element of an entry (knowledge-cell XML)."""
    ins = entry.insertion
    body = ""
    if ins is not None:
        twist = "" if ins.twist_angle is None else f"<twist_angle>{ins.twist_angle!r}</twist_angle>"
        body = (f"<insertion><search_radius>{ins.search_radius!r}</search_radius>"
                f"<meet_force>{ins.meet_force!r}</meet_force>"
                f"<embed_force>{ins.embed_force!r}</embed_force>"
                f"<embed_depth>{ins.embed_depth!r}</embed_depth>{twist}</insertion>")  # fmt: skip
    return (f'<electrical_connector name="{entry.name}"><connector_type>'
            f"{entry.connector_type.value}</connector_type><lock_type>{entry.lock_type.value}"
            f"</lock_type>{body}</electrical_connector>")  # fmt: skip


class ContactModel(NamedTuple):
    """kappa per state, arrays over ``CONTACT_STATES``.

    e: (7, 6) bool constrained axes; f: (7,) N force threshold along the insertion axis;
    d: (7,) m depth threshold past the mouth (NaN where the state has none).
    """

    e: np.ndarray
    f: np.ndarray
    d: np.ndarray


def contact_model(p: ConnectorParams) -> ContactModel:
    """kappa = {e, f, d} of every contact state for connector ``p`` (module table)."""
    nan = float("nan")
    f = {FREE: 0.0, SURFACE: p.meet_force, ENTERED: 0.0, JAMMED: p.jam_force,
         BOTTOMED: p.embed_force, MISSED: 0.0, LOCKED: p.embed_force}  # fmt: skip
    d = {FREE: nan, SURFACE: nan, ENTERED: nan, JAMMED: nan, BOTTOMED: p.embed_depth,
         MISSED: p.embed_depth + p.miss_margin, LOCKED: p.embed_depth}  # fmt: skip
    n = len(CONTACT_STATES)
    return ContactModel(np.array([_E[s] for s in range(n)], bool),
                        np.array([f[s] for s in range(n)]), np.array([d[s] for s in range(n)]))  # fmt: skip


def classify(p: ConnectorParams, wrench, depth, xp=np):
    """Contact state (module table) of one observation.

    Args:
      p: ``ConnectorParams``.
      wrench: (6,) wrench the plug applies on the environment, hole frame (N, N m); the
        insertion axis is -z, so the pressing force is ``-wrench[2]``.
      depth: () m, travel of the tip past the estimated mouth along the insertion axis.
      xp: ``numpy`` or ``jax.numpy``.

    Returns:
      () int state index into ``CONTACT_STATES`` (never ``LOCKED``).
    """
    press = -wrench[2]
    lateral = xp.sqrt(wrench[0] ** 2 + wrench[1] ** 2)
    bottom = depth >= p.embed_depth - p.depth_tol
    entered = depth >= p.found_travel
    s = xp.where(press >= p.meet_force, SURFACE, FREE)
    s = xp.where(entered, ENTERED, s)
    hard = xp.logical_or(press >= p.jam_force, lateral >= p.jam_lateral)
    jam = xp.logical_and(xp.logical_and(entered, xp.logical_not(bottom)), hard)
    s = xp.where(jam, JAMMED, s)
    s = xp.where(xp.logical_and(bottom, press >= p.embed_force), BOTTOMED, s)
    s = xp.where(depth > p.embed_depth + p.miss_margin, MISSED, s)
    return s
