"""Memory up front: what a run holds (drillmc.resources.memory_needed) against what the process
may have (memory_available), refused in one line naming the setting and the limit."""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import drillmc
from drillmc import resources
from drillmc.errors import ConfigError

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"


def _config(*overrides: str, samples: int | None = None) -> drillmc.Config:
    return drillmc.load_config(None, overrides=list(overrides), samples=samples)


# --------------------------------------------------------------------------------------------
# memory_needed


@pytest.mark.parametrize("in_memory", [False, True])
def test_keys_are_the_settings(in_memory, paper_step):
    needed = resources.memory_needed(paper_step, in_memory=in_memory)
    assert tuple(needed) == resources.KEYS
    assert all(isinstance(v, int) and v >= 0 for v in needed.values())


def test_long_run_counts_the_time_grid():
    config = _config("simulation.t_end=2e7", samples=1)
    assert config.n_times == 2_000_000_001
    needed = resources.memory_needed(config, in_memory=False)
    assert needed["simulation.t_end"] >= 8 * config.n_times  # the grid alone: 16 GB
    assert needed["simulation.t_end"] >= 16e9
    assert max(needed, key=needed.get) == "simulation.t_end"


def test_big_items_are_not_undercounted():
    config = _config("output.dtype=float64", samples=1000)
    n, t = config.n_samples, config.n_times
    rows, width = min(config.chunk_samples, n), min(config.chunk_times, t)
    to_file = resources.memory_needed(config, in_memory=False)
    in_memory = resources.memory_needed(config, in_memory=True)
    # the parameter matrix and the result's parameters and summaries
    n_summary = len(drillmc.SUMMARY_NAMES)
    assert to_file["simulation.n_samples"] >= n * (13 + 13 + n_summary) * 8
    # ... and in memory the whole trajectories
    assert in_memory["simulation.n_samples"] >= 2 * n * t * 8 + n * (13 + n_summary) * 8
    # two windows of both trajectories, and the padding chunk of a file
    buffers = to_file["output.chunk_samples"] + to_file["output.chunk_times"]
    assert buffers >= 5 * rows * width * 8
    # the grid, and a whole block computed again to blank a failed sample
    assert to_file["simulation.t_end"] >= 8 * t + 2 * rows * t * 8


def test_chunk_sizes_are_clipped_to_the_run():
    big = _config(
        "output.chunk_samples=16777216",
        "output.chunk_times=16777216",
        "simulation.t_end=1.0",
        samples=3,
    )
    small = _config("simulation.t_end=1.0", samples=3)
    assert resources.memory_needed(big, in_memory=False) == resources.memory_needed(
        small, in_memory=False
    )


def test_the_count_covers_what_a_run_allocates(tmp_path):
    """numpy's allocations in a run, traced, stay within the count (without its margin)."""
    for in_memory in (True, False):
        config = _config(
            "simulation.t_end=20.0", "output.dtype=float64", "output.chunk_times=512", samples=300
        )
        path = None if in_memory else tmp_path / f"run{in_memory}.h5"
        drillmc.run(config.replace(n_samples=2), path, progress=False).close()  # compiled
        if path is not None:
            path.unlink()
        tracemalloc.start()
        try:
            result = drillmc.run(config, path, progress=False)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        result.close()
        needed = sum(resources.memory_needed(config, in_memory=in_memory).values())
        assert peak <= needed, (in_memory, peak, needed)
        if in_memory:  # the count is not wildly above what is used either
            assert needed < 3 * peak


# --------------------------------------------------------------------------------------------
# check_memory


def test_paper_run_to_a_file_fits():
    config = drillmc.load_config(PAPER)
    assert config.n_samples == 10_000
    resources.check_memory(config, in_memory=False)


def test_long_run_is_refused_naming_t_end(monkeypatch):
    config = _config("simulation.t_end=2e7", samples=1)
    # the limit of a 24 GB machine, whatever this one has
    monkeypatch.setattr(
        resources, "_limits", lambda: [(24 * 10**9, "the physical memory available")]
    )
    with pytest.raises(ConfigError) as info:
        resources.check_memory(config, in_memory=False)
    text = str(info.value)
    assert info.value.key == "simulation.t_end"
    assert "2,000,000,001 output times" in text and "physical memory" in text
    assert "lower simulation.t_end or raise simulation.output_dt" in text
    assert len(text.splitlines()) == 1


def test_run_beyond_any_machine_is_refused():
    # 128 samples x 2e9 times of float64 in one block: 4 TB
    config = _config("simulation.t_end=2e7", "output.dtype=float64", samples=128)
    with pytest.raises(ConfigError) as info:
        resources.check_memory(config, in_memory=False)
    assert info.value.key == "simulation.t_end"
    assert any(w in info.value.message for w in ("physical memory", "ulimit -v", "cgroup"))


def test_in_memory_run_is_refused_naming_n_samples(monkeypatch):
    config = _config("output.dtype=float64", samples=100_000)  # 16 GB of trajectories
    monkeypatch.setattr(
        resources, "_limits", lambda: [(8 * 10**9, "the physical memory available")]
    )
    resources.check_memory(config, in_memory=False)  # to a file it fits
    with pytest.raises(ConfigError) as info:
        resources.check_memory(config, in_memory=True)
    assert info.value.key == "simulation.n_samples"
    assert "to a file (drillmc.run's path)" in info.value.message
    assert "float32" in info.value.message


def test_margin(monkeypatch):
    config = _config(samples=1000)
    need = sum(resources.memory_needed(config, in_memory=True).values())
    wanted = int(need * resources.MARGIN_FACTOR) + resources.MARGIN_BYTES + 1
    monkeypatch.setattr(resources, "_limits", lambda: [(wanted, "the physical memory available")])
    resources.check_memory(config, in_memory=True)
    monkeypatch.setattr(resources, "_limits", lambda: [(need, "the physical memory available")])
    with pytest.raises(ConfigError):
        resources.check_memory(config, in_memory=True)


def test_no_readable_limit_refuses_nothing(monkeypatch):
    monkeypatch.setattr(resources, "_limits", lambda: [])
    resources.check_memory(_config("simulation.t_end=2e7", samples=128), in_memory=True)
    assert resources.memory_available() == sys.maxsize


def test_ulimit_is_named_when_it_applies():
    """Under ``ulimit -v`` of this process's size + 300 MB a run needing ~0.8 GB is refused."""
    script = textwrap.dedent(
        """
        import resource
        import drillmc
        from drillmc import resources

        with open("/proc/self/status") as f:
            kb = int(next(line.split()[1] for line in f if line.startswith("VmSize:")))
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = kb * 1024 + 300 * 10**6
        if hard != resource.RLIM_INFINITY and hard < limit:
            print("SKIP")
            raise SystemExit
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        assert resources.memory_available() <= 300 * 10**6
        small = drillmc.load_config(None, samples=100)
        resources.check_memory(small, in_memory=False)  # a small run still fits
        big = drillmc.load_config(None, overrides=["output.dtype=float64"], samples=5000)
        try:
            resources.check_memory(big, in_memory=True)  # 0.8 GB of trajectories
        except drillmc.ConfigError as exc:
            print(exc)
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr
    if proc.stdout.strip() == "SKIP":
        pytest.skip("the hard address-space limit is below what the test sets")
    line = proc.stdout.strip()
    assert line.startswith("simulation.n_samples: the run needs about"), line
    assert "ulimit -v" in line and "this process already maps" in line


# --------------------------------------------------------------------------------------------
# memory_available


def test_available_is_the_least_limit():
    limits = resources._limits()  # noqa: SLF001
    assert limits, "no memory limit readable on Linux"
    assert resources.memory_available() == min(b for b, _ in limits)
    meminfo = Path("/proc/meminfo").read_text()
    kb = int(next(line.split()[1] for line in meminfo.splitlines() if "MemAvailable" in line))
    # the physical figure is MemAvailable (read again: it moves a little)
    assert abs(resources._physical()[0] - kb * 1024) < 2**30  # noqa: SLF001
    assert 0 < resources.memory_available() <= kb * 1024 + 2**30


def _fake_cgroup(tmp: Path, version: int, limit: str, usage: int, cache: int) -> Path:
    proc = tmp / "proc"
    (proc / "self").mkdir(parents=True)
    mount = tmp / "cg"
    leaf = mount / "job" / "step"
    leaf.mkdir(parents=True)
    if version == 2:
        (proc / "self" / "cgroup").write_text("0::/job/step\n")
        (proc / "self" / "mountinfo").write_text(
            f"30 24 0:26 / {mount} rw,nosuid - cgroup2 cgroup2 rw\n"
        )
        (leaf / "memory.max").write_text(f"{limit}\n")
        (leaf / "memory.current").write_text(f"{usage}\n")
        (leaf / "memory.stat").write_text(f"anon 1\ninactive_file {cache}\nactive_file 5\n")
        (mount / "job" / "memory.max").write_text("max\n")
    else:
        (proc / "self" / "cgroup").write_text("5:memory:/job/step\n1:cpu:/\n")
        (proc / "self" / "mountinfo").write_text(
            f"31 24 0:27 / {mount} rw - cgroup cgroup rw,memory\n"
        )
        (leaf / "memory.limit_in_bytes").write_text(f"{limit}\n")
        (leaf / "memory.usage_in_bytes").write_text(f"{usage}\n")
        (leaf / "memory.stat").write_text(f"cache 9\ntotal_inactive_file {cache}\n")
        (mount / "memory.limit_in_bytes").write_text(f"{2**63 - 4096}\n")  # unlimited
    return proc


@pytest.mark.parametrize("version", [1, 2])
def test_cgroup_limit(version, tmp_path):
    proc = _fake_cgroup(tmp_path, version, str(8 * 10**9), 3 * 10**9, 10**9)
    left, where = resources._cgroup(proc)  # noqa: SLF001
    assert left == 8 * 10**9 - 3 * 10**9 + 10**9  # reclaimable cache counts as left
    assert "cgroup memory limit 8 GB" in where and "2 GB is in use" in where


@pytest.mark.parametrize("version", [1, 2])
def test_unlimited_cgroup(version, tmp_path):
    unlimited = "max" if version == 2 else str(2**63 - 4096)
    assert resources._cgroup(_fake_cgroup(tmp_path, version, unlimited, 1, 0)) is None  # noqa: SLF001


def test_resources_imports_neither_numba_nor_the_kernel():
    tree = ast.parse(Path(resources.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add("." * node.level + (node.module or ""))
    assert "numba" not in imported and ".kernel" not in imported
    assert imported <= set(sys.stdlib_module_names) | {
        "numpy",
        ".config",
        ".errors",
        ".schema",
        "__future__",
    }


def test_summary_count_matches_the_kernel():
    from drillmc.kernel import LANES, N_STATE, SUMMARY_NAMES  # noqa: PLC0415

    assert resources.N_SUMMARY == len(SUMMARY_NAMES)
    assert (resources.N_STATE, resources.LANES) == (N_STATE, LANES)
    assert np.dtype("float64").itemsize == 8


FAULTS = """
import resource, sys
import numpy as np
from drillmc import resources
if sys.argv[1] == "reuse":
    assert resources.reuse_freed_memory()
np.ones(2**20)  # numpy's first allocations
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):  # a fit's generations: the same 20 arrays of 5 MB each, written
    arrays = [np.ones(640_000) for _ in range(20)]
    del arrays
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_freed_arrays_are_reused_without_faulting_their_pages_again():
    def faults(mode: str) -> int:
        run = subprocess.run([sys.executable, "-c", FAULTS, mode], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        return int(run.stdout)

    pages = 10 * 20 * 640_000 * 8 // 4096  # every page of every array, once each
    # glibc returns the freed arrays at its heap's top and faults them in again
    assert faults("reuse") < pages / 10 < faults("default")  # the first arrays' pages only
