"""KML and KMZ areas, as Google Earth saves them, through the one load_area."""

from __future__ import annotations

import json
import logging
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
import shapely

from tests.geo.helpers import FLY, GEOD, offset, uavfleet
from tests.geo.test_geojson import EXPECTED, L_SHAPE, ORIGIN, SQUARE, TRIANGLE, field, grid
from uavfleet.geo import AreaError, area_from_geojson, load_area
from uavfleet.geo.kml import DEFAULT_CELL_SIZE_M

#: shared/ lies beside the checkout (in CI too): the file exactly as Google Earth saved it.
GOOGLE_EARTH = Path(__file__).resolve().parents[3] / "shared/data/kml/google-earth-polygon.kml"
needs_google_earth = pytest.mark.skipif(
    not GOOGLE_EARTH.exists(), reason="shared/data/kml is not beside this checkout"
)

HEADER = '<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">'


def coordinates(points, altitude=True):
    """KML coordinates text from local metres around ORIGIN (lon,lat,alt, trailing space)."""
    out = []
    for x, y in points:
        lat, lon = offset(*ORIGIN, x, y)
        out.append(f"{lon!r},{lat!r}" + (",0" if altitude else ""))
    out[-1] = out[0]
    return " ".join(out) + " "


def polygon(outer, *inner):
    rings = [
        f"<outerBoundaryIs><LinearRing><coordinates>{coordinates(outer)}</coordinates>"
        "</LinearRing></outerBoundaryIs>"
    ]
    rings += [
        f"<innerBoundaryIs><LinearRing><coordinates>{coordinates(r)}</coordinates>"
        "</LinearRing></innerBoundaryIs>"
        for r in inner
    ]
    return f"<Polygon><tessellate>1</tessellate>{''.join(rings)}</Polygon>"


def point(x, y):
    lat, lon = offset(*ORIGIN, x, y)
    return f"<Point><coordinates>{lon!r},{lat!r},0</coordinates></Point>"


def placemark(name, geometry):
    return f"<Placemark><name>{name}</name>{geometry}</Placemark>"


def document(*items, folder=False):
    body = "".join(items)
    if folder:
        body = f"<Folder><name>survey</name>{body}</Folder>"
    return f"{HEADER}<Document><name>farm.kmz</name>{body}</Document></kml>"


# The hand-checked L-field of test_geojson: the triangle as an inner boundary of the area (it
# reaches past the field, so that is a separate no-fly placemark), the square as an inner one.
L_FIELD = document(
    placemark("L-field", polygon(L_SHAPE, SQUARE)),
    placemark("No-fly triangle", polygon(TRIANGLE)),
    placemark("base", point(7, -3)),
    folder=True,
)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def kmz(tmp_path, name, members):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for member, text in members.items():
            archive.writestr(member, text)
    return path


def test_the_l_field_in_kml_is_the_same_area_as_in_geojson(tmp_path):
    area = load_area(write(tmp_path, "field.kml", L_FIELD), cell_size_m=10)
    assert grid(area) == EXPECTED and area.base_cell == (0, 0) and area.name == "L-field"
    assert area == area_from_geojson(field(name="L-field", cell_size_m=10))  # field by field


def test_a_kmz_as_google_earth_zips_it(tmp_path):
    from_kml = load_area(write(tmp_path, "field.kml", L_FIELD), cell_size_m=10)
    doc = kmz(tmp_path, "field.kmz", {"doc.kml": L_FIELD, "files/icon.png": "not a png"})
    assert load_area(doc, cell_size_m=10) == from_kml
    # No doc.kml: the first .kml at the root is the document.
    other = kmz(tmp_path, "other.kmz", {"files/old.kml": "<kml/>", "survey.kml": L_FIELD})
    assert load_area(other, cell_size_m=10) == from_kml
    # Told apart by content too: a KMZ without its suffix, a KML named .xml.
    assert load_area(doc.rename(tmp_path / "field.zip"), cell_size_m=10) == from_kml
    assert load_area(write(tmp_path, "field.xml", L_FIELD), cell_size_m=10) == from_kml


def test_the_cell_size_defaults_and_options_override(tmp_path, caplog):
    path = write(tmp_path, "field.kml", L_FIELD)
    default = load_area(path)
    assert default.cell_size_m == DEFAULT_CELL_SIZE_M == 10.0
    coarse = load_area(path, cell_size_m=20, name="coarse", heading_deg=0)
    assert (coarse.rows, coarse.cols, coarse.name) == (2, 3, "coarse")
    camera = load_area(path, camera={"hfov_deg": 84, "vfov_deg": 62, "altitude_m": 12})
    assert camera.cell_size_m == pytest.approx(14.42, abs=0.01) and camera.altitude_m == 12


@needs_google_earth
def test_the_file_google_earth_saved(caplog):
    with caplog.at_level(logging.WARNING, logger="uavfleet.geo"):
        area = load_area(GOOGLE_EARTH)
    assert area.name == "Untitled Polygon" and area.cell_size_m == DEFAULT_CELL_SIZE_M
    # Checked against the polygon itself (shapely, in degrees: fine over 100 m), cell by cell.
    text = GOOGLE_EARTH.read_text()
    corners = [
        tuple(map(float, c.split(",")[:2]))
        for c in re.search(r"<coordinates>(.*?)</coordinates>", text, re.S)[1].split()
    ]
    outline = shapely.Polygon(corners)
    cells = np.argwhere(np.ones(area.shape, bool))
    latlon = area.cells_to_latlon(cells)
    inside = shapely.contains_xy(outline, latlon[:, 1], latlon[:, 0])
    assert np.array_equal(inside.reshape(area.shape), ~area.obstacles)
    assert area.free_cells == 46
    # No base placemark: the base is the free cell nearest the first corner, and it is said.
    free = np.argwhere(~area.obstacles)
    lon0, lat0 = corners[0]
    free_latlon = area.cells_to_latlon(free)
    _, _, dist = GEOD.inv(
        np.full(len(free), lon0), np.full(len(free), lat0), free_latlon[:, 1], free_latlon[:, 0]
    )
    assert tuple(free[int(np.argmin(dist))]) == area.base_cell
    assert f"the base is cell [{area.base_cell.row}, {area.base_cell.col}]" in caplog.text
    assert "nearest the area's first corner" in caplog.text
    # Rotated to the field's own long side, the grid wastes fewer cells.
    turned = load_area(GOOGLE_EARTH, heading_deg=-20.5)
    assert turned.rows * turned.cols < area.rows * area.cols


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (document(), "KML has no polygon placemark for the area"),
        (
            document(placemark("a", polygon(L_SHAPE)), placemark("b", polygon(SQUARE))),
            r"KML has 2 area polygon placemarks \['a', 'b'\]; keep one",
        ),
        (
            document(placemark("a", polygon(L_SHAPE)), placemark("pin", point(5, -5))),
            r"placemark 1 'pin': a point is only understood as the base",
        ),
        (
            document(
                placemark("a", polygon(L_SHAPE)),
                placemark("base", point(5, -5)),
                placemark("Home", point(5, -15)),
            ),
            r"need at most one point placemark named 'base', found 2",
        ),
        (
            document(placemark("a", polygon(L_SHAPE)), placemark("base", point(100, 100))),
            r"the base point .* is outside the 4x6 grid",
        ),
        (
            document(
                placemark("a", polygon(L_SHAPE)),
                placemark("track", "<LineString><coordinates>0,0 1,1</coordinates></LineString>"),
            ),
            r"placemark 1 'track': a LineString is not understood",
        ),
        (
            document(
                placemark("a", polygon(L_SHAPE)),
                "<GroundOverlay><name>photo</name></GroundOverlay>",
            ),
            r"KML GroundOverlay 'photo' is not understood",
        ),
        (
            document(
                placemark(
                    "a", "<MultiGeometry>" + polygon(L_SHAPE) + point(5, -5) + "</MultiGeometry>"
                )
            ),
            r"a point is only understood as the base, alone in a placemark",
        ),
        (document(placemark("empty", "")), r"placemark 0 'empty': the placemark has no geometry"),
        (
            document(placemark("a", polygon([(0, 0), (40, -30), (40, 0), (0, -30), (0, 0)]))),
            r"placemark 0 'a': not a valid polygon at lat .*Self-intersection",
        ),
        (
            document(placemark("a", polygon(L_SHAPE, [(100, 0), (110, 0), (110, -10), (100, 0)]))),
            r"placemark 0 'a': not a valid polygon .*Hole lies outside shell",
        ),
        (
            document(
                placemark("a", polygon(L_SHAPE)),
                placemark("no-fly far", polygon([(100, 0), (110, 0), (110, -10), (100, 0)])),
            ),
            r"placemark 1 'no-fly far': the no-fly zone lies outside the area polygon",
        ),
        (f"{HEADER}<Document>", "not a KML file: broken XML"),
        ("<html><body>hello</body></html>", r"its root element is <html>, not <kml>"),
    ],
)
def test_what_kml_cannot_say_is_refused_naming_the_file(tmp_path, body, message):
    with pytest.raises(AreaError, match=rf"bad\.kml: .*{message}"):
        load_area(write(tmp_path, "bad.kml", body))


def test_coordinates_are_checked_as_written(tmp_path):
    good = coordinates(L_SHAPE)
    first = good.split()[1]
    lon, lat = first.split(",")[:2]
    cases = {
        # fastkml's geometry view silently drops a nan position; the raw one is refused.
        "nan": (good.replace(first, f"{lon},nan,0"), "latitude must be finite"),
        "inf": (good.replace(first, f"inf,{lat},0"), "longitude must be finite"),
        "swapped": (good.replace(first, f"{lat},{lon},0"), r"is not a latitude in \[-90, 90\]"),
        "2d-and-3d": (good.replace(first, f"{lon},{lat}"), None),  # mixed is fine
        "unclosed": (" ".join(good.split()[:-1]), "the ring is not closed"),
        "short": (" ".join(good.split()[:2] + good.split()[:1]), "at least 4 positions"),
        "text": (good.replace(first, "east,north"), "KML that fastkml cannot read"),
    }
    for name, (coords, message) in cases.items():
        body = document(
            placemark("a", polygon(L_SHAPE).replace(good, coords)), placemark("base", point(5, -5))
        )
        path = write(tmp_path, f"{name}.kml", body)
        if message is None:
            assert load_area(path).free_cells == 18
        else:
            with pytest.raises(AreaError, match=rf"{name}\.kml: .*{message}"):
                load_area(path)


def test_entities_are_not_expanded(tmp_path):
    bomb = (
        '<?xml version="1.0"?><!DOCTYPE kml [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>'
        '<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>&c;</name>'
        + polygon(L_SHAPE)
        + "</Placemark></kml>"
    )
    area = load_area(write(tmp_path, "bomb.kml", bomb))
    assert "aaaa" not in area.name


def test_bad_kmz_archives(tmp_path):
    with pytest.raises(AreaError, match=r"empty.kmz: the KMZ archive holds no .kml document"):
        load_area(kmz(tmp_path, "empty.kmz", {"files/a.png": "x"}))
    broken = tmp_path / "broken.kmz"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(AreaError, match=r"broken.kmz: not a KMZ archive that can be read"):
        load_area(broken)


def test_fly_refuses_a_bad_cell_size_on_one_line(tmp_path):
    write(tmp_path, "field.kml", L_FIELD)
    result = uavfleet(*FLY.split(), "--area", "field.kml", "--cell-size-m", "-1", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    # refused where it is typed, before the area is read (as NaN and inf are)
    assert result.stderr.strip().splitlines() == [
        "error: argument --cell-size-m: must be a number > 0, got -1 (see 'uavfleet fly --help')"
    ]


@pytest.mark.e2e
@pytest.mark.zenoh
@pytest.mark.slow
def test_a_kmz_field_flies_end_to_end(tmp_path):
    kmz(tmp_path, "field.kmz", {"doc.kml": L_FIELD})
    result = uavfleet(
        "demo",
        "--area",
        "field.kmz",
        "--cell-size-m",
        "20",
        "--uavs",
        "2",
        "--policy",
        "baseline:greedy",
        "--time-scale",
        "10",
        "--out",
        "out",
        "--quiet",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    area = load_area(tmp_path / "field.kmz", cell_size_m=20)
    assert summary["coverage"] == 1.0 and summary["returned"] == [0, 1]
    assert summary["free_cells"] == area.free_cells == sum(summary["cells_per_vehicle"])
    assert summary["base"] == list(area.base_cell)
