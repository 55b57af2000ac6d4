"""Every script in ``benchmarks/`` answers ``--help``: its options are what its README section
names, so a help text that does not format (an unescaped ``%`` in argparse) is a broken command."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.cli_run import ROOT, cli_env

SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py"))


def test_the_scripts_are_found() -> None:
    assert len(SCRIPTS) >= 8, SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_benchmark_help(script) -> None:
    result = subprocess.run(
        [sys.executable, str(script), "--help"],
        cwd=ROOT,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout and "Traceback" not in result.stderr
