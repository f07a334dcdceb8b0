"""``drillmc compare FIT.h5 ... -o CMP`` (issue 21 point 3): validated fits of the excerpt side by
side, ranked on the validation window, their information criteria from the posterior's
likelihood; the refusals; the files' sources and crash safety. Fits of two generations (their
quality is not what is tested here)."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from drillmc import calibration as cal
from drillmc.cli import main
from drillmc.files import sha256
from drillmc.measurement import read_measurement

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
RIG_2DOF = ROOT / "configs" / "rig_2dof.toml"


def calibrate(out: Path, window: tuple[str, str], *args: str) -> Path:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cal, "GENERATIONS", 2)
        mp.setattr(cal, "POLISH_ITERATIONS", 2)
        assert (
            main(["calibrate", str(RIG), "-o", str(out), "--window", *window, "--quiet", *args])
            == 0
        )
    return out


#: The fit and validation windows of the fits the comparison tests make.
FIT, VALIDATE = ("37", "39"), ("--validate", "39", "41")


def validated_fits(where: Path) -> dict[str, Path]:
    """Two validated fits of the excerpt, the paper model's and a 2-inertia chain's."""
    return {
        "paper": calibrate(where / "paper.fit.h5", FIT, "--fit", "k,T_sb1", *VALIDATE),
        "chain": calibrate(
            where / "chain.fit.h5",
            FIT,
            "--model",
            str(RIG_2DOF),
            "--fit",
            "k_2,J_2,T_sb1",
            *VALIDATE,
        ),
    }


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    where = tmp_path_factory.mktemp("compare")
    fit, val = FIT, VALIDATE
    return validated_fits(where) | {
        "other_validate": calibrate(
            where / "v.fit.h5", fit, "--fit", "k", "--validate", "39", "40.5"
        ),
        "other_window": calibrate(where / "w.fit.h5", ("37", "38.5"), "--fit", "k", *val),
        "plain": calibrate(where / "plain.fit.h5", fit, "--fit", "k"),
    }


@pytest.fixture(scope="module")
def compared(fits, tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "cmp"
    assert (
        main(["compare", str(fits["paper"]), str(fits["chain"]), "-o", str(out), "--quiet"]) == 0
    )
    return out


def test_the_information_criteria_are_the_posterior_s_normalised_likelihood(fits, compared):
    with h5py.File(compared.with_suffix(".h5")) as f:
        n = int(f.attrs["residuals_n"])
        rows = {
            str(label.decode() if isinstance(label, bytes) else label): i
            for i, label in enumerate(f["label"][:])
        }
        table = {
            name: f[name][:]
            for name in (
                "cost_fit",
                "k",
                "minus_2_log_likelihood",
                "aic",
                "bic",
                "cost_validate",
                "rank",
            )
        }
    for i in range(2):
        J, k = table["cost_fit"][i], table["k"][i]
        m2ll = n * (math.log(2 * math.pi * J) + 1)
        assert table["minus_2_log_likelihood"][i] == pytest.approx(m2ll, rel=1e-12)
        assert table["aic"][i] == pytest.approx(m2ll + 2 * k, rel=1e-12)
        assert table["bic"][i] == pytest.approx(m2ll + k * math.log(n), rel=1e-12)
    assert sorted(table["k"]) == [2, 3]
    # n and J_best are those of calibration.log_probability at the fit: -2 log L is its
    # value there (times -2) plus the Gaussian's normalisation n log(2 pi J_best)
    record = read_measurement(RIG)
    prob = cal.problem(record, (37.0, 39.0), ("k", "T_sb1"))
    assert cal.residual_count(prob) == n
    with h5py.File(fits["paper"]) as f:
        x = np.array([cal._to_search(name, f[f"best/{name}"][()]) for name in prob.names])
    J = table["cost_fit"][rows["paper"]]
    logp = cal.log_probability(prob, x[None], cal.Noise(J, n, 0.0))[0]
    assert -2 * logp + n * math.log(2 * math.pi * J) == pytest.approx(
        table["minus_2_log_likelihood"][rows["paper"]], rel=1e-9
    )
    # ranked on the validation window
    assert list(np.argsort(table["rank"])) == list(np.argsort(table["cost_validate"]))


def test_cmp_names_its_sources_by_path_and_sha256(fits, compared):
    chosen = [fits["paper"], fits["chain"]]
    with h5py.File(compared.with_suffix(".h5")) as f:
        paths = [p.decode() if isinstance(p, bytes) else p for p in f["source_path"][:]]
        digests = [d.decode() if isinstance(d, bytes) else d for d in f["source_sha256"][:]]
        assert f.attrs["drillmc_kind"] == "compare"
        assert f.attrs["record_digest"] == sha256(RIG)
    assert paths == [str(p.resolve()) for p in chosen]
    assert digests == [sha256(p) for p in chosen]
    text = compared.with_suffix(".md").read_text()
    for path in chosen:
        assert f"`{path.resolve()}` (SHA-256 {sha256(path)}): " in text
    assert "Ranked by the cost on the validation window" in text
    # each search's budget: the paper's 2 parameters from 0.6.0's Sobol' points (32), the
    # chain's 3 from exactly 15 Halton points each
    assert "of 32 (16 a parameter, sobol start)" in text
    assert "of 45 (15 a parameter, halton start)" in text
    with h5py.File(compared.with_suffix(".h5")) as f:
        assert f["population"][:].tolist() == [32, 45]
    for name in ("cycles", "signals", "ranking"):
        assert compared.with_name(f"cmp.{name}.png").stat().st_size > 0
    assert main(["verify", str(compared.with_suffix(".h5")), "--quiet"]) == 0


def test_the_figures_of_merit_are_the_fit_files(fits, compared):
    with h5py.File(compared.with_suffix(".h5")) as cmp, h5py.File(fits["paper"]) as fit:
        for name in ("stuck_fraction", "cycle_width", "stuck_torque_change"):
            assert cmp[f"record/validate/{name}"][()] == pytest.approx(
                fit.attrs[f"validate_measured_{name}"]
            )
            assert cmp[f"merit/validate/{name}"][0] == pytest.approx(
                fit.attrs[f"validate_fitted_{name}"], nan_ok=True
            )


@pytest.mark.parametrize(
    ("other", "words"),
    [
        ("other_validate", "has the validation window [39, 40.5] s"),
        ("other_window", "has the fit window [37, 38.5] s"),
        ("plain", "has no validation; calibrate it again with --validate"),
    ],
)
def test_fits_that_do_not_compare_are_refused_in_one_line(fits, other, words, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(fits["paper"]), str(fits[other]), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
    if other != "plain":
        assert str(fits["paper"]) in err and str(fits[other]) in err  # both named
    assert list(tmp_path.iterdir()) == []


def test_a_file_that_is_not_a_fit_is_refused(fits, compared, tmp_path, capsys):
    for path in (RIG, compared.with_suffix(".h5")):
        assert main(["compare", str(fits["paper"]), str(path), "-o", str(tmp_path / "cmp")]) == 2
        err = capsys.readouterr().err
        assert "FIT.h5" in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_only_an_earlier_comparison_of_the_same_fits_is_replaced(fits, tmp_path, capsys):
    argv = [
        "compare",
        str(fits["paper"]),
        str(fits["chain"]),
        "-o",
        str(tmp_path / "cmp"),
        "--quiet",
    ]
    mine = tmp_path / "cmp.md"
    mine.write_text("my notes\n")
    assert main(argv) == 2
    assert "cmp.md" in capsys.readouterr().err and mine.read_text() == "my notes\n"
    mine.unlink()
    assert main(argv) == 0 and main(argv) == 0  # its own: replaced
    assert main(["compare", str(fits["chain"]), "-o", str(tmp_path / "cmp"), "--quiet"]) == 2
    assert "replaces only an earlier analysis" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("strace") is None, reason="needs strace")
def test_a_compare_killed_before_its_end_leaves_no_cmp_md(fits, tmp_path):
    """Killed at the last moment before CMP.md is whole, the rename of its partial (the
    figures and CMP.h5 come first), it leaves no CMP.md; the next comparison completes."""
    out = tmp_path / "cmp"
    argv = [
        sys.executable,
        "-m",
        "drillmc",
        "compare",
        str(fits["paper"]),
        str(fits["chain"]),
        "-o",
        str(out),
        "--quiet",
    ]
    partial = tmp_path / "cmp.md.partial"
    proc = subprocess.run(
        [
            "strace",
            "-f",
            "-qq",
            "-o",
            "/dev/null",
            "-P",
            str(partial),
            "-e",
            "inject=rename:signal=KILL:when=1",
            *argv,
        ]
    )
    assert proc.returncode != 0 and partial.exists()  # killed there, its partial whole
    assert not (tmp_path / "cmp.md").exists()
    assert (tmp_path / "cmp.h5").exists()  # written before it
    subprocess.run(argv, check=True)
    assert (tmp_path / "cmp.md").read_text().startswith("<!-- drillmc compare of: ")
    assert not partial.exists()


def test_fits_of_different_costs_are_not_compared():
    """Two fits alike in record and windows but summed by different cost weights (0.9.0's and
    this version's) are refused, naming both rules; one without ``cost_weights`` is 0.9.0's."""
    from types import SimpleNamespace

    from drillmc.compare import Entry, _check_alike
    from drillmc.errors import ConfigError

    def entry(name: str, digest: str, **attrs) -> Entry:
        base = {
            "source_digest": "d",
            "window": np.array([37.0, 41.0]),
            "validate_window": np.array([41.0, 45.0]),
        }
        return Entry(Path(name), digest, SimpleNamespace(attrs=base | attrs, data={}))

    new = entry("a.fit.h5", "1", cost_weights=cal.describe_weights())
    old = entry("b.fit.h5", "2")  # written before cost_weights existed: 0.9.0's
    with pytest.raises(ConfigError) as caught:
        _check_alike([new, old])
    message = caught.value.message
    assert "another cost" in message and "speed 0.75, cycle 0.25" in message
    assert cal.describe_weights() in message
    old_too = entry("c.fit.h5", "3", cost_weights="speed 0.75, cycle 0.25")
    with pytest.raises(ConfigError):
        _check_alike([new, old_too])
