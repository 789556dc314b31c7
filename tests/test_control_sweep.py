"""Issue 15: the robustness sweep is reproducible from a seed and gives the same numbers on any executor."""

import concurrent.futures as cf

import numpy as np

from pmdyn.control.study import perturbed_cases, run_case, sweep

KEYS = ("rms_error", "max_error", "peak_force", "saturated_s")


def _numbers(rows):
    return np.array([[r[k] for k in KEYS] for r in rows])


def test_sweep_same_numbers_on_every_executor():
    cases = perturbed_cases(4, seed=3, t_end=0.08)
    serial = _numbers([run_case(c) for c in cases])
    pooled = _numbers(sweep(cases, workers=2, progress=False))
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        threaded = _numbers(sweep(cases, executor=ex, progress=False))
    assert np.array_equal(serial, pooled) and np.array_equal(serial, threaded)


def test_perturbed_cases_reproducible_from_seed():
    a, b, c = perturbed_cases(5, seed=9), perturbed_cases(5, seed=9), perturbed_cases(5, seed=10)
    assert a == b and a != c
    scales = [x["plant"]["platform_mass_scale"] for x in a]
    assert all(0.8 <= s <= 1.2 for s in scales)


def test_sweep_same_numbers_on_a_local_dask_cluster():
    """``dask.distributed`` (a pinned requirement) runs the same sweep on a local cluster of two worker
    processes through the client's ``concurrent.futures`` executor, with the same numbers."""
    from dask.distributed import Client, LocalCluster

    cases = perturbed_cases(4, seed=5, t_end=0.06)
    serial = _numbers([run_case(c) for c in cases])
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        rows = sweep(cases, executor=client.get_executor(), progress=False)
    assert np.array_equal(serial, _numbers(rows))
