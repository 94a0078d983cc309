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
"""

from __future__ import annotations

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
    "classify",
    "connector_entry",
    "connector_entry_xml",
    "contact_model",
    "params_from_entry",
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


def params_from_entry(entry) -> ConnectorParams:
    """Checks a connector's schema entry and returns its ``ConnectorParams``.

    Args:
      entry: a ``knowledge.ElectricalConnector`` (e.g. ``KnowledgeCell.instances[name]``).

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
