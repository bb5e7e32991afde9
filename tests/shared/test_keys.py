from __future__ import annotations

import pytest

from shared import keys
from shared.bus import intersects


def test_builders_follow_the_architecture_table():
    assert keys.scan("r1") == "liftnav/r1/sensor/scan"
    assert keys.cmd_vel("r1") == "liftnav/r1/cmd/vel"
    assert keys.nav_goal("r2") == "liftnav/r2/nav/goal"
    assert keys.building_map("gdc", "3") == "liftnav/building/gdc/map/3"
    assert keys.building_transform("gdc", "2") == "liftnav/building/gdc/transform/2"
    assert keys.elevator_claim("gdc", "east") == "liftnav/building/gdc/elevator/east/claim"
    assert keys.sim_clock() == "liftnav/sim/clock"
    assert keys.truth_elevator("east") == "liftnav/sim/truth/elevator/east"
    assert keys.health("nav", "r1") == "liftnav/health/nav/r1"
    assert keys.alive("nav", "r1") == "liftnav/alive/nav/r1"


def test_wildcard_builders_match_their_concrete_keys():
    assert intersects(keys.building_map("gdc", "3"), keys.building_maps("gdc"))
    assert intersects(keys.health("nav", "r1"), keys.health_all())
    assert intersects(keys.alive("recorder", "r1"), keys.alive_all())
    assert intersects(keys.truth_people(), keys.SIM_TRUTH_ALL)
    assert intersects(keys.scan("r1"), keys.all_keys())
    assert not intersects(keys.scan("r1"), keys.health_all())


@pytest.mark.parametrize("bad", ["", "a/b", "r*", "r 1", "x$", "q?", "#", "@x", 3, None])
def test_ids_with_key_syntax_are_rejected_naming_the_id(bad):
    with pytest.raises(keys.InvalidId) as e:
        keys.scan(bad)
    assert "robot" in str(e.value)


def test_remap_replaces_a_leading_prefix_only():
    assert (
        keys.remap("liftnav/r1/sensor/scan", "liftnav/r1", "liftnav/r2") == "liftnav/r2/sensor/scan"
    )
    assert (
        keys.remap("liftnav/r10/sensor/scan", "liftnav/r1", "liftnav/r2")
        == "liftnav/r10/sensor/scan"
    )
    assert keys.remap("liftnav/r1", "liftnav/r1", "replay/r1") == "replay/r1"
