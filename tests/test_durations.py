"""The order the two workers take the test files in (``tests/conftest.py``, :data:`DURATIONS`):
collected longest first by ``tests/durations.json``, which ``--record-durations`` writes."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import DURATIONS, ROOT


def _pytest(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def test_the_files_are_collected_longest_first():
    seconds = json.loads(DURATIONS.read_text())
    done = _pytest("--collect-only", "-q", "-n", "0")
    assert done.returncode == 0, done.stderr
    files = list(dict.fromkeys(line.partition("::")[0] for line in done.stdout.splitlines()
                               if "::" in line))  # fmt: skip
    weights = [seconds.get(f, 0.0) for f in files]
    assert weights == sorted(weights, reverse=True)
    assert files[0] == max(seconds, key=seconds.get)  # the longest file is handed out first


def test_the_recorded_files_exist():
    """A renamed or removed file in durations.json would leave its successor last."""
    missing = [f for f in json.loads(DURATIONS.read_text()) if not (ROOT / f).is_file()]
    assert not missing, f"tests/durations.json names files that are gone: {missing}"


def test_record_durations_writes_each_file_s_seconds_whole(tmp_path):
    target = tmp_path / "durations.json"
    done = _pytest("-q", "-n", "2", "tests/test_sizes.py", "--record-durations", str(target))
    assert done.returncode == 0, done.stderr
    recorded = json.loads(target.read_text())
    assert list(recorded) == ["tests/test_sizes.py"] and recorded["tests/test_sizes.py"] >= 0.0
    assert [p.name for p in tmp_path.iterdir()] == ["durations.json"]  # no partial left


def test_xdist_hands_the_files_out_in_the_collected_order(pytestconfig):
    """Without ``--no-loadscope-reorder`` (pyproject.toml's addopts), xdist orders the files by
    their number of tests instead."""
    assert pytestconfig.getoption("loadscopereorder") is False
