"""Both asset branches: a local MENAGERIE_ROOT, and a failed download with a clear error."""

import os

import pytest

from bttamp.sim.assets import AssetError, load_spec


@pytest.mark.skipif("MENAGERIE_ROOT" not in os.environ, reason="needs the offline menagerie")
def test_local_root_loads_cassie():
    model = load_spec("agility_cassie", "scene").compile()
    assert (model.nq, model.nv, model.nu, model.neq) == (35, 32, 10, 4)


def test_failed_download_names_the_variable(tmp_path, monkeypatch):
    monkeypatch.delenv("MENAGERIE_ROOT", raising=False)
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", (tmp_path / "no-such-mirror").as_uri())
    with pytest.raises(AssetError, match="MENAGERIE_ROOT"):
        load_spec("agility_cassie", "scene")


def test_missing_root_names_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(AssetError, match="MENAGERIE_ROOT"):
        load_spec("agility_cassie")


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(AssetError, match="Unknown robot"):
        load_spec("agility_casie")
