"""The rig comparison's candidates (issue 28 point 2): the four best models of 0.9.0 x the two
readings x the two instruments, each a model file that loads with its sensors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from benchmarks import rig_comparison as rc
from drillmc.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def test_the_candidates_are_model_x_reading_x_instrument():
    names = rc.candidates(rc.BEST_MODELS)
    assert len(names) == len(set(names)) == 16
    assert {"2dof_stribeck-string-none", "1dof-bit-lag", "2dof_coulomb-bit-none"} <= set(names)
    assert len(rc.candidates(rc.BEST_MODELS + rc.OTHER_MODELS)) == 28


def test_each_candidate_s_model_file_has_its_sensors(tmp_path):
    for name in rc.candidates(rc.BEST_MODELS):
        model, reading, instrument = name.split("-")
        config = load_config(rc.model_file(name, tmp_path))
        base = load_config(ROOT / "configs" / f"rig_{model}.toml")
        assert config.model == base.model
        assert config.sensors.torque.name == reading
        assert config.sensors.instrument.name == instrument
        assert config.sensors.names == (("tau_torque", "tau_speed") if instrument == "lag" else ())


def test_an_unknown_candidate_is_refused_in_one_line(tmp_path):
    args = [
        sys.executable,
        "-m",
        "benchmarks.rig_comparison",
        "2dof-motor-lag",
        "--out",
        str(tmp_path),
    ]
    p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 2 and "unknown candidate 2dof-motor-lag" in p.stderr
    assert not any(tmp_path.iterdir())
