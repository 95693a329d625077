"""CpgFlight-v0: gymnasium's checker, seeded determinism, the vector env, the baseline."""
import ast
import math
import pathlib
import xml.etree.ElementTree as ET

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cpg_gym
from cpg_gym.loop_adapter import LoopAdapter, N_CORRECTIONS
from cpg_gym.policies import RandomPolicy, reference_policy, rollout
from cpg_gym.task import N_OBS, FlightTask, FlightTaskConfig

PACKAGE = pathlib.Path(__file__).resolve().parents[1]
ROOT = PACKAGE.parents[1]
SHORT = {'episode_s': 1.0}


def _trajectory(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append(np.append(obs, [reward, terminated, truncated]))
        if terminated or truncated:
            break
    return np.array(out, dtype=object)


def test_registered_and_gymnasium_checker_passes():
    env = gymnasium.make('CpgFlight-v0', **SHORT)
    assert env.spec.id == cpg_gym.ENV_ID
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (N_OBS,)
    assert env.action_space.shape == (N_CORRECTIONS,)


def test_same_seed_same_actions_same_trajectory_bit_for_bit():
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.3, 0.3, (40, N_CORRECTIONS)).astype(np.float32)
    a = _trajectory(gymnasium.make('CpgFlight-v0', **SHORT), 3, actions)
    b = _trajectory(gymnasium.make('CpgFlight-v0', **SHORT), 3, actions)
    assert len(a) == len(b) > 10
    for x, y in zip(a, b):
        assert np.array_equal(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    c = _trajectory(gymnasium.make('CpgFlight-v0', **SHORT), 4, actions)
    assert not np.array_equal(np.asarray(a[0], dtype=float), np.asarray(c[0], dtype=float))


def test_resets_randomize_the_initial_state_within_the_configured_bounds():
    config = FlightTaskConfig(**SHORT)
    task = FlightTask(config)
    warm_v = task.warm.state[3:6]
    starts = []
    for seed in range(6):
        task.reset(np.random.default_rng(seed))
        starts.append(task.adapter.sim_state)
    starts = np.array(starts)
    # Perturbed, then up to a beat of lead-in (a random phase): every start differs, from
    # the warm state too, and stays near it (100 m up, within a beat's swing of velocity).
    assert len({s.tobytes() for s in starts} | {task.warm.state.tobytes()}) == 7
    assert np.all(np.abs(starts[:, 2] + config.initial_altitude_m) < 1.0)
    assert np.all(np.linalg.norm(starts[:, 3:6] - warm_v, axis=1) < 2.0)


def test_zero_action_is_the_controller_bit_for_bit():
    """The reference policy's flight is the controller's own: the adapter's hook adds
    nothing when the corrections are zero."""
    config = FlightTaskConfig(**SHORT)
    task = FlightTask(config)
    bare = LoopAdapter(task.warm, correct=False)
    # The same start on a loop without the hook: the same draws, the same lead-in.
    twin = FlightTask(config, task.warm)
    twin.adapter = bare
    task.reset(np.random.default_rng(11), setpoint=(5.6, 0.0, 0.0))
    twin.reset(np.random.default_rng(11), setpoint=(5.6, 0.0, 0.0))
    assert np.array_equal(bare.sim_state, task.adapter.sim_state)
    policy = reference_policy()
    for _ in range(30):
        task.begin_step(policy(task.observation()))
        task.adapter.loop.step_tick()
        bare.loop.step_tick()
    assert np.array_equal(task.adapter.sim_state, bare.sim_state)
    assert np.array_equal(task.adapter.loop.cpg.state, bare.loop.cpg.state)


@pytest.mark.parametrize('index', range(N_CORRECTIONS))
def test_each_action_channel_moves_its_cpg_parameter_by_its_bound(index):
    config = FlightTaskConfig(**SHORT)
    task = FlightTask(config)
    task.reset(np.random.default_rng(0), setpoint=(5.6, 0.0, 0.0))
    loop = task.adapter.loop
    task.begin_step(np.zeros(N_CORRECTIONS))
    base = task.adapter.controller.update(loop.vehicle_state())
    task.reset(np.random.default_rng(0), setpoint=(5.6, 0.0, 0.0))
    a = np.zeros(N_CORRECTIONS)
    a[index] = 0.5
    task.begin_step(a)
    moved = task.adapter.controller.update(loop.vehicle_state())
    b = 0.5 * config.correction_bounds[index]
    off_b, off_m = base.phase_offsets_rad, moved.phase_offsets_rad

    def d(key):
        return (off_m[key] - off_b[key] + math.pi) % (2 * math.pi) - math.pi

    rp, rl = ('right_pitch', 'right_flap'), ('right_lead_lag', 'right_flap')
    lp, ll = ('left_pitch', 'left_flap'), ('left_lead_lag', 'left_flap')
    if index == 0:
        assert moved.frequency_hz - base.frequency_hz == pytest.approx(b, abs=1e-12)
    elif index == 1:       # Delta_0: both wings' lead-lag offsets
        assert (d(rl), d(ll), d(rp), d(lp)) == pytest.approx((b, b, 0, 0), abs=1e-9)
    elif index == 2:       # Eq. 20: Delta_21 = Delta - delta, Delta_65 = Delta + delta
        assert (d(rp), d(lp), d(rl), d(ll)) == pytest.approx((-b, b, -b, b), abs=1e-9)
    elif index == 3:
        am, ab = moved.amplitudes_rad, base.amplitudes_rad
        assert am['right_lead_lag'] - ab['right_lead_lag'] == pytest.approx(b, abs=1e-12)
        assert am['left_lead_lag'] - ab['left_lead_lag'] == pytest.approx(-b, abs=1e-12)
    else:                  # the wings' Delta_32 apart by 2 b
        assert (d(rl), d(ll), d(rp), d(lp)) == pytest.approx((b, -b, 0, 0), abs=1e-9)


def test_vector_entry_point_matches_single_envs():
    n = 3
    venv = gymnasium.make_vec('CpgFlight-v0', num_envs=n,
                              vectorization_mode='vector_entry_point', **SHORT)
    assert isinstance(venv.unwrapped, cpg_gym.CpgFlightVectorEnv)
    assert venv.observation_space.shape == (n, N_OBS)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-0.2, 0.2, (12, n, N_CORRECTIONS)).astype(np.float32)
    obs, _ = venv.reset(seed=20)
    assert np.array_equal(reference_policy(venv)(obs), np.zeros((n, N_CORRECTIONS)))
    rows = [obs]
    for a in actions:
        obs, rewards, terminated, truncated, _ = venv.step(a)
        rows.append(np.concatenate([obs, rewards[:, None]], axis=1))
    for i in range(n):
        single = gymnasium.make('CpgFlight-v0', **SHORT)
        o, _ = single.reset(seed=20 + i)
        assert np.array_equal(o, rows[0][i])
        for k, a in enumerate(actions):
            o, r, *_ = single.step(a[i])
            assert np.array_equal(o, rows[k + 1][i, :N_OBS])
            assert r == rows[k + 1][i, N_OBS]


def test_vector_env_autoresets_an_ended_vehicle_next_step():
    venv = cpg_gym.CpgFlightVectorEnv(num_envs=2, episode_s=0.05)
    obs0, _ = venv.reset(seed=1)
    ends = []
    for _ in range(6):
        obs, rewards, terminated, truncated, _ = venv.step(np.zeros((2, N_CORRECTIONS)))
        ends.append((terminated | truncated).copy())
    ends = np.array(ends)
    # 5 control ticks per episode: truncated at step 5, reset (reward 0) at step 6.
    assert ends[4].all() and not ends[:4].any() and not ends[5].any()
    venv2 = cpg_gym.CpgFlightVectorEnv(num_envs=2, episode_s=0.05)
    first, _ = venv2.reset(seed=1)
    assert np.array_equal(first, obs0)


def test_wingbeat_action_period_flies_a_beat_per_step():
    env = cpg_gym.CpgFlightEnv(action_period='wingbeat', **SHORT)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(N_CORRECTIONS, dtype=np.float32))
    assert info['t'] == pytest.approx(env.task.ticks_per_beat * 0.01)
    assert env.task.ticks_per_beat == 11


def test_reference_policy_beats_a_random_policy_on_short_episodes():
    """3-s episodes, seeds 0 and 1: the controller flies both; uniform random corrections
    depart (tumble) within them and lose the termination penalty."""
    env = gymnasium.make('CpgFlight-v0', episode_s=3.0)
    seeds = (0, 1)
    ref = [rollout(env, reference_policy(env), seed) for seed in seeds]
    rnd = [rollout(env, RandomPolicy(np.random.default_rng(seed)), seed) for seed in seeds]
    assert not any(r['termination'] for r in ref)
    assert all(r['termination'].startswith('tumble') for r in rnd)
    assert min(r['return'] for r in ref) > max(r['return'] for r in rnd)


def test_options_are_validated_with_a_reason():
    with pytest.raises(ValueError, match='action_period'):
        FlightTaskConfig(action_period='tick')
    with pytest.raises(ValueError, match='not available yet'):
        FlightTaskConfig(turbulence_intensity=0.5)
    with pytest.raises(TypeError, match='unknown options'):
        cpg_gym.CpgFlightEnv(wind=1.0)


def test_package_layout_and_pure_core():
    root = ET.parse(PACKAGE / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == 'cpg_gym'
    assert root.find('export/build_type').text == 'ament_python'
    email = root.find('maintainer').get('email')
    assert '.' in email.split('@')[1] and len(email.split('@')[1].split('.')[-1]) >= 2
    assert (PACKAGE / 'resource' / 'cpg_gym').exists()
    assert 'install_scripts=$base/lib/cpg_gym' in (PACKAGE / 'setup.cfg').read_text()
    log = ROOT / 'log' / 'latest_build' / 'logger_all.log'
    if log.exists():
        assert "'src/cpg_gym' with type 'ros.ament_python'" in log.read_text()
    for path in (PACKAGE / 'cpg_gym').glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ''] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert name.split('.')[0] not in ('rclpy', 'sensor_msgs', 'nav_msgs',
                                                  'cpg_interfaces'), f'{path.name}: {name}'


def test_observed_body_state_is_what_the_controller_sees():
    task = FlightTask(FlightTaskConfig(**SHORT))
    task.reset(np.random.default_rng(2))
    for _ in range(7):
        task.adapter.loop.step_tick()
    seen, read = task.adapter.vehicle_state(), task.adapter.body_state()
    for name in ('position_ned_m', 'velocity_frd_m_s', 'euler_rad', 'rates_frd_rad_s'):
        assert np.allclose(getattr(seen, name), getattr(read, name), rtol=0, atol=1e-12), name
    assert seen.climb_rate_m_s == pytest.approx(read.climb_rate_m_s, abs=1e-12)


def test_arrows_run_one_way_nothing_below_imports_cpg_gym():
    for package in ('cpg_bringup', 'cpg_controller', 'cpg_flight_sim', 'cpg_network'):
        for path in (ROOT / 'src' / package / package).rglob('*.py'):
            assert 'cpg_gym' not in path.read_text(), f'{path} imports up a layer'


def test_episodes_fly_the_warm_start_scenarios_command_path():
    task = FlightTask(FlightTaskConfig(**SHORT))
    assert task.adapter.loop.options == task.warm.options
    assert task.warm.options.command_interpolation == 'hermite'   # paper_flight: trajectory
