"""Building files for map_mux tests: copies of the real GDC building with absolute map paths."""

from __future__ import annotations

from pathlib import Path

import yaml

from tests.conftest import GDC_BUILDING


def gdc_copy(
    tmp: Path, extra_floors: list[dict] | None = None, drop_elevators_on: tuple[str, ...] = ()
) -> Path:
    """Write ``tmp/building.yaml``: the GDC building, maps by absolute path, optional extra
    floors."""
    doc = yaml.safe_load(GDC_BUILDING.read_text())
    for f in doc["floors"]:
        f["map"] = str((GDC_BUILDING.parent / f["map"]).resolve())
    for f in extra_floors or []:
        doc["floors"].append(f)
    for e in doc["elevators"]:
        for fid in drop_elevators_on:
            e["stops"].pop(fid, None)
    path = tmp / "building.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
