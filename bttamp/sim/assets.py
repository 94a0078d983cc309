"""Robot assets: MuJoCo Menagerie models through the ``mujoco_menagerie`` package.

Offline machines point the package at a local copy with ``MENAGERIE_ROOT``;
online machines let it download and cache. Either way project code asks for a
``mujoco.MjSpec`` here and edits it in code (DESIGN.md: no copied XML).
"""

from __future__ import annotations

import mujoco
import mujoco_menagerie as mm

__all__ = ["AssetError", "load_spec"]


class AssetError(RuntimeError):
    """A robot model could not be found or downloaded."""


def load_spec(robot: str, entry: str | None = None) -> mujoco.MjSpec:
    """Returns a fresh, editable spec of a menagerie robot.

    Args:
      robot: menagerie name, e.g. ``"agility_cassie"``.
      entry: entry point, e.g. ``"scene"`` or ``"cassie"``; None for the default model.

    Raises:
      AssetError: unknown robot or entry, or the model is neither under
        ``MENAGERIE_ROOT`` nor downloadable. The message says what to set.
    """
    try:
        return mm.get(robot).spec(entry)
    except (mm.UnknownRobotError, mm.UnknownEntryPointError) as e:
        raise AssetError(str(e)) from None
    except mm.MenagerieError as e:
        raise AssetError(
            f"could not load menagerie robot {robot!r}: {e}.\n"
            "On a machine without internet, set MENAGERIE_ROOT to the absolute path of a "
            "folder holding the menagerie robot folders (e.g. "
            "`export MENAGERIE_ROOT=$(realpath ../shared/menagerie)`); otherwise check the "
            "network and MENAGERIE_BASE_URL / MENAGERIE_CACHE_DIR."
        ) from None
