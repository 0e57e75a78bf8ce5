"""spacewarp.dask on a distributed LocalCluster of two worker processes."""

from __future__ import annotations

import numpy as np
import pytest

import spacewarp

da = pytest.importorskip("dask.array", reason="the Dask tests need dask[array] and distributed (pip install spacewarp[dask])")
distributed = pytest.importorskip("distributed")

from spacewarp import dask as swdask  # noqa: E402
from spacewarp import pygem  # noqa: E402


@pytest.mark.filterwarnings("ignore:Sending large graph")
def test_a_local_cluster_equals_the_in_memory_result_bit_for_bit() -> None:
    n = 10_000_000
    points = np.random.default_rng(7).uniform(-1, 1, (n, 3))
    twist = spacewarp.deformation("twist", axis="z", range=[-1, 1], angle_deg=120)
    expect = twist.apply(points)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.nthreads()) == 2
            # Two workers of one thread on this machine's cores: each block gets the rest.
            assert swdask.threads_per_task() == max(1, (__import__("os").cpu_count() or 1) // 2)
            arr = da.from_array(points, chunks=(n // 10, 3))
            assert arr.numblocks == (10, 1)
            out = swdask.apply(twist, arr).compute()
            assert out.dtype == np.float64 and np.array_equal(out, expect)
            # A PyGeM object reaches the workers through its recipe.
            ffd = pygem.FFD([3, 3, 3])
            ffd.box_origin = [-1.0, -1.0, -1.0]
            ffd.box_length = [2.0, 2.0, 2.0]
            ffd.array_mu_x[1, 1, 1] = 0.3
            small = da.from_array(points[:200_000], chunks=(50_000, 3))
            assert np.array_equal(swdask.apply(ffd, small).compute(), ffd(points[:200_000]))


def test_bad_arrays_and_arguments_are_refused() -> None:
    twist = spacewarp.deformation("twist", axis="z", range=[-1, 1], angle_deg=120)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        swdask.apply(twist, da.zeros((10, 2)))
    with pytest.raises(TypeError):
        swdask.apply(object(), da.zeros((10, 3)))
    # Columns split across blocks are joined first.
    pts = np.random.default_rng(8).uniform(-1, 1, (1000, 3))
    out = swdask.apply(twist, da.from_array(pts, chunks=(100, 2)), threads=1).compute(scheduler="threads")
    assert np.array_equal(out, twist.apply(pts))
