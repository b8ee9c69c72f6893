"""gear_env.parallel: the job layer gives the same results on every backend, in job order."""

from __future__ import annotations

import os

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np
import pytest

from gear_env import parallel
from gear_env.analysis.chaosmap import chaos_map, map_chunk
from gear_env.params import ModelParams

# A small map: 2 variances × 5 ω × 2 seeds, short runs (a few seconds on one core).
GRID = dict(omegas=np.linspace(0.5, 1.3, 5), param="variance", values=[0.0, 0.00522],
            seeds=2, transient=50, n_periods=64, steps_per_period=32, chunk=2)
ARRAYS = ("lyapunov", "regime", "dispersion", "diverged")


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def _same(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


def _job(*, x: int, seed: int) -> tuple[int, float]:
    return x, float(np.random.default_rng(seed).normal())


def test_run_jobs_returns_results_in_job_order_and_reports_each_once():
    seen = []
    jobs = [{"x": i, "seed": 10 + i} for i in range(5)]
    out = parallel.run_jobs(_job, jobs, workers=2, progress=False,
                            on_result=lambda i, r: seen.append(i))
    assert [r[0] for r in out] == list(range(5))
    assert out[3][1] == float(np.random.default_rng(13).normal())
    assert sorted(seen) == list(range(5))


def test_local_map_equals_the_serial_classifier():
    from gear_env.analysis.regime import classify_sweep

    local = chaos_map(None, workers=2, **GRID)
    ref = classify_sweep(ModelParams(), GRID["omegas"], variance=0.00522, seed=1, transient=50,
                         n_periods=64, steps_per_period=32)
    assert local.lyapunov.shape == (2, 5, 2)
    assert np.array_equal(local.lyapunov[1, :, 1], [r.lyapunov for r in ref])
    assert np.array_equal(local.dispersion[1, :, 1], [r.dispersion for r in ref])
    codes = {"periodic": 0, "quasi-periodic": 1, "chaotic": 2}
    assert local.regime[1, :, 1].tolist() == [codes[r.regime] for r in ref]


def test_ray_map_is_bit_identical_to_local(ray_session):
    local = chaos_map(None, workers=2, **GRID)
    remote = chaos_map(None, backend="ray", **GRID)
    _same(local, remote)
    assert ray_session.is_initialized()  # the shared session is left to the fixture


def test_ray_and_local_give_the_same_job_results(ray_session):
    # Ray workers import jobs by module: a library function, not one of this test file.
    jobs = [dict(params=ModelParams(), omegas=[0.6 + 0.1 * i], variance=0.00522, seed=i,
                 transient=20, n_periods=64, steps_per_period=32) for i in range(3)]
    a = parallel.run_jobs(map_chunk, jobs, backend="ray", progress=False)
    b = parallel.run_jobs(map_chunk, jobs, workers=2, progress=False)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x["lyapunov"], y["lyapunov"])


def test_a_job_error_surfaces_unchanged_from_both_backends(ray_session):
    bad = [dict(params=ModelParams(), omegas=[0.8], variance=-1.0, seed=0, transient=1,
                n_periods=64, steps_per_period=32)]
    for backend in ("local", "ray"):
        with pytest.raises(ValueError, match=r"^`variance` must be a finite number >= 0, got -1.0.$"):
            parallel.run_jobs(map_chunk, bad, backend=backend, workers=1, progress=False)


def test_a_diverging_cell_is_marked_not_raised():
    # k71 = 1e4 makes the mesh 100x stiffer: 8 RK4 steps per period blow up (checked:
    # lyapunov() refuses it as non-finite), while k71 = 1 is the MODEL.md default.
    res = map_chunk(params=ModelParams().replace(k71=1e4), omegas=[0.8], variance=0.0, seed=0,
                    transient=20, n_periods=64, steps_per_period=8)
    assert res["diverged"].tolist() == [True]
    assert res["regime"][0] == -1 and np.isnan(res["lyapunov"][0])
    cm = chaos_map(None, [0.8, 1.0], "k71", [1.0, 1e4], transient=20, n_periods=64,
                   steps_per_period=8, workers=1)
    assert cm.diverged.tolist() == [[[False], [False]], [[True], [True]]]
    assert np.all(np.isfinite(cm.lyapunov[0])) and cm.summary()["diverged"] == 2


@pytest.mark.parametrize(
    ("backend", "address", "match"),
    [("dask", None, "`backend` must be one of 'local', 'ray'"),
     ("local", "auto", "needs `backend` 'ray'"),
     ("ray", "no port here", "`address` must be 'auto' or HOST:PORT"),
     ("ray", "127.0.0.1:99999", "port between 1 and 65535")],
)
def test_bad_backend_or_address_is_one_sentence(backend, address, match):
    with pytest.raises(ValueError, match=match):
        parallel.run_jobs(_job, [{"x": 0, "seed": 0}], backend=backend, address=address)


_DRIVER = """
import os, sys, time
sys.path.insert(0, {here!r})
from gear_env import parallel


def job(*, i, pids):
    with open(os.path.join(pids, str(i)), "w") as f:
        f.write(str(os.getpid()))
    time.sleep(120)


if __name__ == "__main__":
    parallel.run_jobs(job, [dict(i=i, pids=sys.argv[1]) for i in range(2)], workers=2,
                      progress=False)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.skipif(os.name != "posix", reason="signals and re-parenting are POSIX's")
def test_local_workers_end_when_the_caller_is_killed(tmp_path):
    # A killed benchmark must not leave workers training into the runs directory that
    # its --resume then writes too.
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    script, pids = tmp_path / "driver.py", tmp_path / "pids"
    pids.mkdir()
    script.write_text(_DRIVER.format(here=str(Path(parallel.__file__).parents[1])))
    proc = subprocess.Popen([sys.executable, str(script), str(pids)])
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        workers = [int(f.read_text()) for f in pids.iterdir()]
        assert len(workers) == 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        deadline = time.monotonic() + 20
        while any(map(_alive, workers)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(map(_alive, workers)), "a worker outlived its killed caller"
    finally:
        proc.kill()
        for pid in filter(_alive, workers):
            os.kill(pid, signal.SIGKILL)
