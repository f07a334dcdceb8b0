"""The asv suite (``asv run``; ``asv run --python=same --quick`` in an installed environment).

asv's conventions: ``time_*`` (seconds), ``peakmem_*`` (bytes), ``track_*`` (samples/s here), so
history can be tracked per commit. The measurements are those of ``python -m benchmarks``
(:mod:`benchmarks.suite`), on fewer samples.
"""

from __future__ import annotations

import numba

from benchmarks import suite

N = 1_024


class Kernel:
    """drillmc's kernel alone and the speed of light, on the same samples."""

    params = (["step", "linear"], [1, 2])
    param_names = ["shape", "threads"]
    timeout = 600

    def setup(self, shape, threads):
        self.config = suite.paper(shape, N)
        self.P = suite.drillmc.parameter_matrix(self.config)
        numba.set_num_threads(threads)
        suite.drillmc.integrate(self.config, self.P[:64])

    def time_kernel(self, shape, threads):
        suite.drillmc.integrate(self.config, self.P)

    def track_kernel_samples_per_second(self, shape, threads):
        return N / suite.kernel_seconds(self.config, self.P, threads, repeat=1)

    track_kernel_samples_per_second.unit = "samples/s"

    def track_speed_of_light_samples_per_second(self, shape, threads):
        return N / suite.speed_of_light_seconds(self.config, self.P, threads, repeat=1)

    track_speed_of_light_samples_per_second.unit = "samples/s"

    def track_fraction_of_speed_of_light(self, shape, threads):
        sol = suite.speed_of_light_seconds(self.config, self.P, threads, repeat=1)
        return sol / suite.kernel_seconds(self.config, self.P, threads, repeat=1)

    track_fraction_of_speed_of_light.unit = "1"


class EndToEnd:
    """``drillmc run`` from TOML to a complete HDF5 file, in a child process."""

    params = ([1_000, 10_000],)
    param_names = ["samples"]
    timeout = 600
    number = 1
    repeat = 3

    def time_cli(self, samples):
        suite.cli_run("step", samples, 2)

    def track_cli_samples_per_second(self, samples):
        return samples / suite.cli_run("step", samples, 2).seconds

    track_cli_samples_per_second.unit = "samples/s"

    def track_cli_peak_rss(self, samples):
        return suite.cli_run("step", samples, 2, extra=("--set", "simulation.t_end=20.0")).peak_rss

    track_cli_peak_rss.unit = "bytes"


class InProcess:
    """Peak memory of a run in this process (asv measures the whole process)."""

    timeout = 600

    def setup(self):
        self.config = suite.paper("step", 2_000, t_end=20.0)
        suite.drillmc.integrate(self.config, suite.drillmc.parameter_matrix(self.config)[:64])

    def peakmem_run_in_memory(self):
        suite.drillmc.run(self.config)


class Peers:
    """The alternatives, per sample."""

    params = (["step", "linear"],)
    param_names = ["shape"]
    timeout = 600

    def setup(self, shape):
        self.config = suite.paper(shape, 4)
        self.P = suite.drillmc.parameter_matrix(self.config)

    def time_reference_per_sample(self, shape):
        suite.reference_runs(self.config, self.P[:1])

    def time_solve_ivp_rtol_1e6_per_sample(self, shape):
        suite.reference_runs(self.config, self.P[:1], rtol=1e-6, atol=1e-9, method="RK45")

    def time_naive_numpy_4_samples(self, shape):
        suite.naive_run(self.config, self.P, self.config.dt)
