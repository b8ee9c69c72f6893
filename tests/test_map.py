"""gear-env map: arrays, figure, JSON, resume after a kill, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gear_env.analysis import chaos_map
from gear_env.analysis import chaosmap as cm_mod
from gear_env.cli import main

SMALL = ["--omega-min", "0.5", "--omega-max", "1.3", "--num-omega", "4", "--param", "variance",
         "--param-min", "0", "--param-max", "0.00522", "--num-param", "2", "--seeds", "2",
         "--transient", "40", "--periods", "64", "--steps-per-period", "32", "--chunk", "2",
         "--workers", "2", "--no-progress"]


def test_map_writes_arrays_figure_and_strict_json(tmp_path, capsys):
    data, fig = tmp_path / "map.npz", tmp_path / "map.png"
    assert main(["map", *SMALL, "--data", str(data), "--out", str(fig), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    with np.load(data) as d:
        assert d["omega"].shape == (4,) and d["values"].tolist() == [0.0, 0.00522]
        for name in ("lyapunov", "regime", "dispersion", "diverged"):
            assert d[name].shape == (2, 4, 2), name
        assert set(np.unique(d["regime"])) <= {0, 1, 2}
        assert d["diverged"].dtype == bool and not d["diverged"].any()
        assert summary["regimes"]["periodic"] == int((d["regime"] == 0).sum())
    assert summary["cells"] == 16 and summary["diverged"] == 0
    assert fig.is_file() and fig.stat().st_size > 10_000
    assert not (tmp_path / ".map.npz.work").exists()  # chunks removed once the map is written


def test_diverged_cells_are_counted_and_json_stays_valid(tmp_path, capsys):
    args = ["map", "--omega-min", "0.8", "--omega-max", "1.0", "--num-omega", "2", "--param", "k71",
            "--param-min", "1", "--param-max", "10000", "--num-param", "2", "--transient", "20",
            "--periods", "64", "--steps-per-period", "8", "--workers", "1", "--no-progress",
            "--data", str(tmp_path / "d.npz"), "--out", str(tmp_path / "d.png"), "--json"]
    assert main(args) == 0
    out = capsys.readouterr().out
    summary = json.loads(out)  # NaN would make this fail: allow_nan=False in the writer
    assert summary["diverged"] == 2 and summary["chaotic_fraction_by_value"][1] is None
    assert "NaN" not in out


def _kill_after_first_chunk(monkeypatch):
    """Make the parallel layer die (as a SIGKILL would) after one chunk was written."""
    from gear_env import parallel

    real = parallel.run_jobs

    def dying(fn, jobs, **kw):
        done = kw.pop("on_result")

        def once(i, res):
            done(i, res)
            raise KeyboardInterrupt

        return real(fn, jobs[:1], **{**kw, "workers": 1}, on_result=once)

    monkeypatch.setattr(parallel, "run_jobs", dying)


def test_a_killed_map_resumes_from_its_chunks(tmp_path, monkeypatch):
    kw = dict(omegas=np.linspace(0.5, 1.3, 4), param="variance", values=[0.0, 0.00522], seeds=1,
              transient=40, n_periods=64, steps_per_period=32, chunk=2, workers=2)
    full = chaos_map(None, **kw)
    work = tmp_path / "work"
    with monkeypatch.context() as m:
        _kill_after_first_chunk(m)
        with pytest.raises(KeyboardInterrupt):
            chaos_map(None, work_dir=work, **kw)
    chunks = list(work.rglob("*.npz"))
    assert len(chunks) == 1
    calls = []
    from gear_env import parallel

    real = parallel.run_jobs
    monkeypatch.setattr(parallel, "run_jobs", lambda fn, jobs, **k: calls.append(len(jobs))
                        or real(fn, jobs, **k))
    resumed = chaos_map(None, work_dir=work, **kw)
    assert calls == [3]  # 4 chunks, one already on disk
    for name in ("lyapunov", "regime", "dispersion", "diverged"):
        a, b = getattr(full, name), getattr(resumed, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


def test_bad_output_paths_fail_before_any_work(tmp_path, capsys):
    assert main(["map", *SMALL, "--data", str(tmp_path / "m.txt")]) == 2
    assert "`--data` must end in .npz" in capsys.readouterr().err
    assert main(["map", *SMALL, "--data", str(tmp_path / "m.npz"),
                 "--out", str(tmp_path / "no" / "m.png")]) == 2
    assert "`--out` must be in an existing directory" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_paper_variances_are_the_model_levels():
    assert cm_mod.PAPER_VARIANCES == (0.000522, 0.00522, 0.0522)


@pytest.mark.parametrize(
    ("change", "message"),
    [({"--param": "gamma"}, "`--param` must be 'variance'"),
     ({"--num-omega": "0"}, "`--num-omega` must be an integer >= 1"),
     ({"--omega-max": "0.2"}, "`--omega-max` must be > `--omega-min`"),
     ({"--omega-min": "-1"}, "`--omega-min` must be a finite number > 0"),
     ({"--param-min": "-0.1"}, "`--param-min` must be >= 0 for the variance"),
     ({"--backend": "spark"}, "`--backend` must be one of 'local', 'ray'"),
     ({"--address": "nowhere"}, "needs `--backend` 'ray'"),
     ({"--backend": "ray", "--address": "not an address"}, "`address` must be 'auto' or HOST:PORT"),
     # Port 1 on the loopback: nothing listens there, the connection is refused at once.
     ({"--backend": "ray", "--address": "127.0.0.1:1"}, "does not reach a Ray cluster")],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, change, message):
    args = list(SMALL)
    for opt, val in change.items():
        if opt in args:
            args[args.index(opt) + 1] = val
        else:
            args += [opt, val]
    code = main(["map", *args, "--data", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "x.npz").exists()


def test_noise_model_reaches_every_cell():
    # noise="ou" goes through the jobs to classify_sweep: the cells equal a direct
    # classify_sweep with the same noise, and differ from the i.i.d. default.
    from gear_env.analysis.regime import classify_sweep

    grid = [0.8, 1.1]
    kw = dict(transient=20, n_periods=64, steps_per_period=32)
    cmap = chaos_map(None, grid, "variance", [0.0522], seed=3, workers=1, noise="ou",
                     noise_tau=10.0, **kw)
    ref = classify_sweep(None, grid, variance=0.0522, seed=3, noise="ou", noise_tau=10.0, **kw)
    assert np.array_equal(cmap.lyapunov[0, :, 0], [r.lyapunov for r in ref])
    assert cmap.options["noise"] == "ou" and cmap.options["noise_tau"] == 10.0
    iid = chaos_map(None, grid, "variance", [0.0522], seed=3, workers=1, **kw)
    assert "noise" not in iid.options and not np.array_equal(iid.lyapunov, cmap.lyapunov)
