"""A two-node Ray cluster on this machine runs a map through its address."""

from __future__ import annotations

import os

os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"

import numpy as np
import pytest

from gear_env.analysis.chaosmap import chaos_map

GRID = dict(omegas=np.linspace(0.5, 1.3, 4), param="mu", values=[0.0, 0.05], seeds=1,
            variance=0.00522, transient=40, n_periods=64, steps_per_period=32, chunk=1)


@pytest.fixture(scope="module")
def cluster():
    cluster_utils = pytest.importorskip("ray.cluster_utils")
    c = cluster_utils.Cluster(initialize_head=True, head_node_args={
        "num_cpus": 1, "include_dashboard": False, "node_ip_address": "127.0.0.1"})
    try:
        c.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        c.wait_for_nodes()
        yield c
    finally:
        import ray

        ray.shutdown()
        c.shutdown()


def test_cluster_map_through_its_address_equals_local(cluster):
    import ray

    local = chaos_map(None, workers=2, **GRID)
    remote = chaos_map(None, backend="ray", address=cluster.address, **GRID)
    assert not ray.is_initialized()  # run_jobs joined, then left the cluster
    for name in ("lyapunov", "regime", "dispersion", "diverged"):
        a, b = getattr(local, name), getattr(remote, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
