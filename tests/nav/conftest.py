"""nav tests' fixtures: the real GDC floor 3 and its map message."""

from __future__ import annotations

import pytest

from shared.building import load_building
from shared.msgs import OccupancyGrid
from shared.msgs.base import Pose2D


@pytest.fixture(scope="module")
def gdc():
    from tests.conftest import GDC_BUILDING

    b = load_building(GDC_BUILDING)
    m = b.load_map("3")
    grid = OccupancyGrid(
        building=b.name,
        floor_id="3",
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=1,
    )
    return b, grid
