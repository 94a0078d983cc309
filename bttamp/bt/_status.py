"""Node statuses, with BehaviorTree.CPP's integer codes (thesis §2.1.2)."""

from __future__ import annotations

import enum


class Status(enum.IntEnum):
    """What a node returns when ticked.

    The integer values are BehaviorTree.CPP v4's ``NodeStatus`` codes, so arrays of
    statuses from the JAX tick (int32) compare directly with these members.
    ``IDLE`` is "not ticked this tick" or "halted"; no tick ever returns it.
    """

    IDLE = 0
    RUNNING = 1
    SUCCESS = 2
    FAILURE = 3


IDLE, RUNNING, SUCCESS, FAILURE = Status.IDLE, Status.RUNNING, Status.SUCCESS, Status.FAILURE


def parse_status(text: str, where: str) -> Status:
    """Parse ``"SUCCESS"``/``"FAILURE"``/``"RUNNING"`` (an XML port value); ``where`` names the node."""
    try:
        status = Status[text.strip().upper()]
    except KeyError:
        status = None
    if status is None or status is IDLE:
        raise ValueError(f"{where}: expected SUCCESS, FAILURE or RUNNING, got {text!r}")
    return status
