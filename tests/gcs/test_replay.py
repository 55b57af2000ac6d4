"""Replay of flight logs: the state document at a chosen time, and the CLI's refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.gcs.conftest import AREA
from uavfleet.gcs.replay import Replay
from uavfleet.geo import load_area

ROOT = Path(__file__).resolve().parents[2]
T0 = 1_800_000_000.0


def _log(path: Path, vehicle: int, records: list[tuple[float, str, dict]]) -> Path:
    lines = [{"t": 0.0, "wall": T0, "vehicle": vehicle, "event": "start", "mission": "m1",
              "area": str(AREA)}]  # fmt: skip
    lines += [{"t": t, "wall": T0 + t, "vehicle": vehicle, "event": e, **f} for t, e, f in records]
    path.write_text("\n".join(json.dumps(x) for x in lines) + '\n{"torn')  # killed mid-line
    return path


def _logs(tmp_path: Path) -> list[Path]:
    area = load_area(AREA)
    lat, lon = area.cell_to_latlon((7, 1))
    return [
        _log(tmp_path / "uav_0.jsonl", 0, [
            (1.0, "phase", {"phase": "exploring"}),
            (2.0, "visit", {"cell": [7, 0]}),
            (3.0, "claim", {"cell": [7, 1], "granted": True}),
            (4.0, "visit", {"cell": [7, 1]}),
            (4.5, "position", {"lat_deg": lat, "lon_deg": lon, "alt_m": 19.5, "battery_pct": 97.0,
                               "mode": "GUIDED"}),
            (9.0, "phase", {"phase": "returning"}),
        ]),
        _log(tmp_path / "uav_1.jsonl", 1, [
            (3.0, "visit", {"cell": [7, 1]}),  # first on (7, 1): the cell is vehicle 1's
            (5.0, "visit", {"cell": [6, 0]}),
        ]),
    ]  # fmt: skip


def test_the_state_at_a_time_holds_what_the_logs_said_by_then(tmp_path):
    replay = Replay(_logs(tmp_path))
    assert replay.mission == "m1" and replay.duration_s == 9.0
    early, late = replay.state(2.5), replay.state(6.0)
    assert early["covered_cells"] == 1 and late["covered_cells"] == 3
    assert late["cells"][7][0] == 0 and late["cells"][7][1] == 1 and late["cells"][6][0] == 1
    assert late["coverage"] == round(3 / replay.area.free_cells, 4)
    v0 = {v["id"]: v for v in late["vehicles"]}[0]
    assert v0["phase"] == "exploring" and v0["cell"] == [7, 1] and v0["claim"] == [7, 1]
    assert v0["alt_m"] == 19.5 and v0["battery_pct"] == 97.0 and v0["link_age_s"] == 1.5
    assert {v["id"]: v["phase"] for v in replay.state()["vehicles"]} == {
        0: "returning",
        1: "starting",
    }
    assert replay.state(-5)["replay"]["t"] == 0.0 and replay.state(99)["replay"]["t"] == 9.0


def _gcs(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavfleet", "gcs", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip


def test_the_cli_refuses_what_it_cannot_show_in_one_line(tmp_path):
    logs = _logs(tmp_path)
    not_a_log = tmp_path / "notes.txt"
    not_a_log.write_text("hello\n")
    cases = [
        (("--replay", str(not_a_log)), "not a uavfleet fly log"),
        (("--replay", str(tmp_path / "missing.jsonl")), "cannot read flight log"),
        (("--replay", str(logs[0]), "--mission", "m1"), "takes no --mission"),
        (("--mission", "m1"), "needs --mission and --connect"),
        (("--mission", "m1", "--connect", "tcp/127.0.0.1:9"), "needs --area"),
        (("--replay", str(logs[0]), "--http", "localhost"), "HOST:PORT"),
        (("--replay", str(logs[0]), "--tiles", "file:///x"), "--tiles must be an http"),
    ]
    for args, message in cases:
        out = _gcs(*args)
        last = out.stderr.strip().splitlines()[-1]
        assert out.returncode == 2 and message in last, (args, out.stderr)
        assert "Traceback" not in out.stderr
