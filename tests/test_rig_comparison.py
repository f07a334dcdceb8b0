"""The rig comparison's candidates (issue 28 point 2): the four best models of 0.9.0 and the
single-disc Stribeck model x the two readings x the two instruments, each a model file that
loads with its sensors, each calibration with its bit-inertia bound."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from benchmarks import rig_comparison as rc
from drillmc.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def test_the_candidates_are_model_x_reading_x_instrument():
    names = rc.candidates(rc.MODELS)
    assert len(names) == len(set(names)) == 20
    assert {"2dof_stribeck-string-none", "1dof-bit-lag", "2dof_coulomb-bit-none"} <= set(names)
    assert "1dof_stribeck-bit-lag" in names
    assert len(rc.candidates(rc.MODELS + rc.OTHER_MODELS)) == 32


def test_each_candidate_s_model_file_has_its_sensors(tmp_path):
    for name in rc.candidates(rc.MODELS):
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


def test_every_candidate_s_bit_inertia_is_searched_from_the_record_s_bound(tmp_path):
    """Each candidate's calibration gets ``--bounds`` on its string's last inertia (issue 28:
    the bit's inertia from the record's lowest estimate up), a parameter it fits, in a form
    ``drillmc calibrate`` reads back to the bound."""
    from benchmarks.rig_inertia import BIT_INERTIA_LOW
    from drillmc.calibration import default_names
    from drillmc.commands.calibrate import _bounds

    for name in rc.candidates(rc.MODELS + rc.OTHER_MODELS):
        model = rc.model_file(name, tmp_path)
        config = load_config(model)
        flag, value = rc.bit_inertia_bounds(model)
        bit = config.model.string_names["J"][-1]
        assert flag == "--bounds" and value.startswith(f"{bit}=")
        (lo, hi) = _bounds([value], default_names(config))[bit]
        assert lo == BIT_INERTIA_LOW and hi > lo


def test_each_calibration_the_comparison_runs_carries_the_bound(tmp_path, monkeypatch):
    """The command the comparison runs for a candidate (and for the winner's other seeds)
    passes that candidate's bound to ``drillmc calibrate``."""
    from types import SimpleNamespace

    commands = []

    def record(args, env=None):
        commands.append(args)
        return SimpleNamespace(seconds=0.0, peak_rss=0)

    monkeypatch.setattr(rc.suite, "run_process", record)
    (tmp_path / "models").mkdir()
    for name, seed in (("1dof-bit-lag", 0), ("2dof_stribeck-string-none", 2)):
        rc.calibrate(name, tmp_path, seed, 1)
        args = commands[-1]
        model = Path(args[args.index("--model") + 1])
        assert args[args.index("--bounds") + 1] == rc.bit_inertia_bounds(model)[1]
        assert args[args.index("--seed") + 1] == str(seed)


def test_the_longest_fits_start_first():
    """The paper model's fits (256 candidates a generation with a lag) first, lags before ideal
    instruments, more inertias before fewer: a reordering of the candidates, nothing lost."""
    names = rc.candidates(rc.MODELS + rc.OTHER_MODELS)
    order = rc.longest_first(names)
    assert sorted(order) == sorted(names)
    assert [n.split("-")[0] for n in order[:4]] == ["1dof"] * 4
    assert [n.split("-")[2] for n in order[:4]] == ["lag", "lag", "none", "none"]
    chain = [n for n in order[4:] if n.endswith("-lag")]
    assert order[4 : 4 + len(chain)] == chain  # every chain model's lag before any ideal one
    inertias = [int(n.split("-")[0].removeprefix("field_")[0]) for n in chain]
    assert inertias == sorted(inertias, reverse=True)


def test_the_comparison_starts_the_longest_first_and_reports_in_the_given_order(
    tmp_path, monkeypatch, capsys
):
    """``main`` hands the fits to its pool longest first (one slot: in that order) and prints
    its table, and hands ``drillmc compare`` the fits, in the candidates' own order."""
    from types import SimpleNamespace

    started, compared = [], []

    def calibrate(name, out, seed, threads, reuse=False, restarts=1):
        started.append((name, seed))
        return name, 1.0, 0, out / f"rig_{name}.seed{seed}.fit.h5"

    def run_process(args, env=None):
        compared.extend(a for a in args if a.endswith(".fit.h5"))
        return SimpleNamespace(seconds=0.0, peak_rss=0)

    names = rc.candidates(("2dof", "1dof"))
    monkeypatch.setattr(rc, "calibrate", calibrate)
    monkeypatch.setattr(rc.suite, "run_process", run_process)
    monkeypatch.setattr(rc, "_winner", lambda path: names[0])
    monkeypatch.setattr(rc, "_validation_cost", lambda fit: 1.0)
    monkeypatch.setattr(
        sys, "argv", ["rig_comparison", *names, "--out", str(tmp_path), "--jobs", "1"]
    )
    rc.main()
    assert started[: len(names)] == [(n, 0) for n in rc.longest_first(names)]
    assert started[len(names) :] == [(names[0], 1), (names[0], 2)]
    assert compared == [str(tmp_path / f"rig_{n}.seed0.fit.h5") for n in names]
    lines = capsys.readouterr().out.split("\n")
    table = [line.split(" | ")[0].removeprefix("| ") for line in lines]
    assert [row for row in table if row in names] == names
