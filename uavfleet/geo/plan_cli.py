"""``uavfleet plan export``: an area as a QGroundControl ``.plan`` (geofence, rally point, a
take-off / survey area / return mission), for QGC or Mission Planner users.

Example::

    uavfleet plan export --area examples/areas/demo-field.json --out mission.plan
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uavfleet.argtypes import altitude_m
from uavfleet.core.atomic import atomic_write_text
from uavfleet.core.errors import UavfleetError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("export",), help="export: write a QGC .plan")
    parser.add_argument("--area", required=True, help="area file (origin JSON, GeoJSON, ...)")
    parser.add_argument("--out", type=Path, required=True, help="the .plan file to write")
    parser.add_argument(
        "--alt-m", type=altitude_m, default=20.0, help="take-off and survey altitude above home"
    )
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")


def run(args: argparse.Namespace) -> int:
    from uavfleet.geo import load_area
    from uavfleet.geo.plan import plan_document

    out: Path = args.out
    if out.is_dir():
        raise UavfleetError(f"--out {out} is a folder; name the .plan file to write")
    if out.exists() and not args.force:
        raise UavfleetError(f"{out} exists; pass --force to replace it")
    if not out.parent.is_dir():
        raise UavfleetError(f"--out {out}: the folder {out.parent} does not exist")
    document = plan_document(load_area(args.area), alt_m=args.alt_m)
    try:  # written whole or not at all
        atomic_write_text(out, json.dumps(document, indent=4) + "\n")
    except OSError as exc:  # the error would name the temporary file, not --out
        raise UavfleetError(f"--out {out}: cannot write it: {exc.strerror or exc}") from None
    polygons = document["geoFence"]["polygons"]
    print(
        f"wrote {out}: a geofence of 1 inclusion and {len(polygons) - 1} exclusion polygon(s), "
        f"1 rally point, {len(document['mission']['items'])} mission items"
    )
    return 0
