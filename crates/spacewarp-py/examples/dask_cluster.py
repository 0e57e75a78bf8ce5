"""Deform 10⁷ points on a Dask cluster of two worker processes, and check the
result against the in-memory one.

    python crates/spacewarp-py/examples/dask_cluster.py
"""

import time

import dask.array as da
import numpy as np
from distributed import Client, LocalCluster

import spacewarp
from spacewarp.dask import apply

if __name__ == "__main__":  # worker processes import this file
    twist = spacewarp.deformation("twist", axis="z", range=[-1, 1], angle_deg=120)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster):
        cloud = da.random.default_rng(0).uniform(-1, 1, (10_000_000, 3), chunks=(1_000_000, 3))
        t = time.perf_counter()
        moved = apply(twist, cloud).compute()
        print(f"{len(moved):,} points on 2 workers in {time.perf_counter() - t:.2f} s")
        same = np.array_equal(moved, twist.apply(cloud.compute()))
        print("equal to the in-memory result bit for bit:", same)
