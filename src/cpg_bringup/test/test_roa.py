"""Regions of attraction (cpg_bringup.studies.roa): a tiny seeded run."""
import math
import time

import numpy as np

from cpg_bringup.studies import roa


def test_orbit_and_small_perturbation_converge_huge_does_not(tmp_path):
    t0 = time.time()
    P = roa.make_map()
    z = roa.straight_orbit(P)
    u, pitch = z[0], math.degrees(z[4])
    extra = [(u, pitch),                      # the orbit itself
             (1.01 * u, 1.01 * pitch),        # 1 % perturbation
             (0.5, 80.0)]                     # far away: slow, nose up 80 deg
    study = roa.run(n=3, seed=0, beats=30, tol=0.1, workers=1, cache_dir=tmp_path / 'c',
                    extra=extra, progress=False)
    pts = study['points']
    assert len(pts) == 6
    assert pts[3]['status'] == 'converged' and pts[4]['status'] == 'converged'
    assert pts[5]['status'] != 'converged'
    assert pts[4]['final_distance'] < pts[4]['distance_history'][0]
    # the same points again come from the cache
    again = roa.run(n=3, seed=0, beats=30, tol=0.1, workers=1, cache_dir=tmp_path / 'c',
                    extra=extra, progress=False)
    assert [p['status'] for p in again['points']] == [p['status'] for p in pts]
    # seeded: the random part is reproducible
    assert np.allclose([p['values'] for p in again['points'][:3]],
                       [p['values'] for p in pts[:3]])
    png = roa.plot(study, tmp_path / 'roa.png')
    assert png.stat().st_size > 1000
    assert time.time() - t0 < 60
