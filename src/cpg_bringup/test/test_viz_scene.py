"""The live view's scene geometry: trail chunks, arrow orientation, frame chains."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cpg_bringup.viz.scene import (chain_pose, quat_to_matrix, quat_x_to, second_moment_radius,
                                   Trail, wing_force_arrows)


def test_trail_keeps_spacing_and_its_chunks_join_and_cover_what_is_kept():
    t = Trail(max_points=450, spacing_m=0.5)
    assert t.add((0.0, 0.0, 0.0)) and not t.add((0.1, 0.0, 0.0))   # closer than the spacing
    assert not t.add((math.nan, 0.0, 0.0))
    for i in range(1, 1000):
        t.add((float(i), 0.0, 0.0))
    chunks = t.chunks(200)
    xs = [p[0] for _, seg in chunks for p in seg]
    assert [k for k, _ in chunks] == [2, 3, 4] and t.first_chunk(200) == 2
    assert sorted(set(xs)) == [float(i) for i in range(550, 1000)]   # the kept points
    for (_, a), (_, b) in zip(chunks, chunks[1:]):
        assert a[-1] == b[0]                                          # the pieces join
    assert [k for k, _ in t.chunks(200, since=999)] == [4]            # only what changed


def test_arrow_turns_x_onto_the_force_and_starts_at_r2_on_each_wing():
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = rng.normal(size=3)
        q = quat_x_to(d)
        np.testing.assert_allclose(quat_to_matrix(q) @ [1, 0, 0], d / np.linalg.norm(d),
                                   atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(quat_x_to([-2, 0, 0])) @ [1, 0, 0], [-1, 0, 0],
                               atol=1e-12)
    r = Rotation.from_euler('xyz', [0.3, -0.2, 0.1]).as_matrix()
    arrows = wing_force_arrows([(np.zeros(3), r), (np.ones(3), np.eye(3))],
                               [(0, 0, 2.0), (1.0, 0, 0)], 0.2, 0.1)
    np.testing.assert_allclose(arrows[0][0], r @ [0, -0.2, 0])      # right span along -y
    np.testing.assert_allclose(arrows[1][0], [1, 1.2, 1])           # left span along +y
    assert arrows[0][2] == pytest.approx(0.2) and arrows[1][2] == pytest.approx(0.1)


def test_second_moment_radius_of_a_uniform_wing_is_r_over_sqrt3():
    n, span = 2000, 0.32
    r = (np.arange(n) + 0.5) * span / n
    assert second_moment_radius(r, np.full(n, 0.15), np.full(n, span / n)) == pytest.approx(
        span / math.sqrt(3), rel=1e-6)


def test_chain_pose_composes_parent_first_and_reports_a_broken_chain():
    q = tuple(Rotation.from_euler('z', 90, degrees=True).as_quat())
    tf = {'b': ('a', (1.0, 0.0, 0.0), q), 'c': ('b', (1.0, 0.0, 0.0), (0, 0, 0, 1))}
    p, r = chain_pose(tf, 'c', 'a')
    np.testing.assert_allclose(p, [1.0, 1.0, 0.0], atol=1e-12)
    assert chain_pose(tf, 'c', 'elsewhere') is None
