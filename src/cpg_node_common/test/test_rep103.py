"""cpg_node_common.rep103: the REP-103 edge conversions against their matrices, exact
round trips (signed zeros and non-finite components included), and no rclpy."""

import numpy as np
from scipy.spatial.transform import Rotation

from cpg_node_common import rep103
from cpg_node_common.import_check import loaded_packages

RNG = np.random.default_rng(103)


def test_vectors_match_the_matrices_and_keep_their_shape():
    v = RNG.normal(size=(7, 5, 3))
    np.testing.assert_array_equal(rep103.ned_to_enu(v), v @ rep103.R_NED_ENU.T)
    np.testing.assert_array_equal(rep103.enu_to_ned(v), v @ rep103.R_NED_ENU.T)
    np.testing.assert_array_equal(rep103.frd_to_flu(v), v @ rep103.R_FLU_FRD.T)
    np.testing.assert_array_equal(rep103.flu_to_frd(v), v @ rep103.R_FLU_FRD.T)
    assert rep103.ned_to_enu([1, 2, 3]).tolist() == [2.0, 1.0, -3.0]
    assert rep103.frd_to_flu([1, 2, 3]).tolist() == [1.0, -2.0, -3.0]
    assert rep103.ned_to_enu(v).shape == v.shape


def test_round_trips_are_exact_bit_for_bit():
    v = np.concatenate([RNG.normal(size=(100, 3)) * 10.0 ** RNG.integers(-300, 300, (100, 1)),
                        [[0.0, -0.0, 0.0], [np.inf, -np.inf, np.nan], [-0.0, 1.0, np.inf]]])
    for there, back in ((rep103.ned_to_enu, rep103.enu_to_ned),
                        (rep103.frd_to_flu, rep103.flu_to_frd)):
        assert back(there(v)).tobytes() == v.tobytes()
        # a component never leaks into another (an inf stays where it was)
        assert np.isnan(there(v[-2:-1])).sum() == 1


def test_quaternions_match_s_r_f_and_round_trip():
    for q in Rotation.random(300, random_state=RNG).as_quat():
        for conv in (rep103.quat_ned_frd_to_enu_flu, rep103.quat_enu_flu_to_ned_frd):
            out = conv(q)
            assert out[3] >= 0.0
            np.testing.assert_allclose(
                Rotation.from_quat(out).as_matrix(),
                rep103.R_NED_ENU @ Rotation.from_quat(q).as_matrix() @ rep103.R_FLU_FRD,
                atol=1e-14)
        back = rep103.quat_enu_flu_to_ned_frd(rep103.quat_ned_frd_to_enu_flu(q))
        np.testing.assert_allclose(back, q if q[3] >= 0 else -q, atol=1e-15)
    # level, heading north in NED = facing +y in ENU
    r = Rotation.from_quat(rep103.quat_ned_frd_to_enu_flu([0.0, 0.0, 0.0, 1.0])).as_matrix()
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_the_package_and_rep103_import_no_ros():
    assert loaded_packages(['cpg_node_common', 'cpg_node_common.rep103'],
                           ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'sensor_msgs',
                            'nav_msgs', 'std_msgs')) == []
