"""gymnasium checks of every registered tirenet environment."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from envs.abs import ABSEnv

IDS = [k for k in gym.registry if k.startswith("tirenet/")]


def test_ids_registered():
    assert "tirenet/ABS-v0" in IDS


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


def _rollout(env_id: str, steps: int = 60, **options):
    env = gym.make(env_id, **options)
    env.action_space.seed(3)
    obs, _ = env.reset(seed=7)
    out = [obs]
    for _ in range(steps):
        obs, r, te, tr, _ = env.step(env.action_space.sample())
        out.append(np.append(obs, r))
        if te or tr:
            break
    return out


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout_every_env(env_id):
    _assert_same(_rollout(env_id), _rollout(env_id))


@pytest.mark.parametrize("mode", ["none", "oracle", "estimated"])
def test_same_seed_same_rollout_abs_modes(mode):
    opts = dict(friction_info=mode, surface="wet_asphalt", surface_after="ice", jump_at_m=10.0)
    _assert_same(_rollout("tirenet/ABS-v0", **opts), _rollout("tirenet/ABS-v0", **opts))


def test_observation_inside_space_and_info():
    env = ABSEnv(friction_info="oracle")
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for k in ("bound_m", "mu_peak", "t_delay_s", "slip", "surface", "time_s"):
        assert k in info
    te = tr = False
    while not (te or tr):
        obs, _, te, tr, info = env.step(np.ones(2, dtype=np.float32))
        assert env.observation_space.contains(obs)
    assert te and info["stopping_distance_m"] > info["bound_m"]


@pytest.mark.parametrize("kwargs", [
    dict(surface="tarmac"), dict(v0_kmh=-10.0), dict(friction_info="psychic"),
    dict(surface_after="ice"), dict(colour="red"), dict(surface="dry_asphalt", surface_after="mud", jump_at_m=5.0),
])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        ABSEnv(**kwargs)


@pytest.mark.parametrize("bias", [float("nan"), float("inf"), "0.1", True, None, 5.0, -5.0])
def test_accel_bias_option_validated(bias):
    with pytest.raises(ValueError, match="accel_bias_mps2"):
        ABSEnv(accel_bias_mps2=bias)


def test_accel_bias_shifts_the_accelerometer_and_what_the_observer_reads():
    assert ABSEnv.default_config()["accel_bias_mps2"] == 0.0
    from envs.abs import G_MPS2

    bias_envs = [ABSEnv(speed_signal="observer", accel_bias_mps2=b) for b in (0.0, 0.3)]
    fed = [[], []]
    for i, env in enumerate(bias_envs):
        obs, _ = env.reset(seed=4)
        real_update = env._speed_obs.update

        def spy(w, a, p, _u=real_update, _i=i):
            fed[_i].append(a)
            return _u(w, a, p)
        env._speed_obs.update = spy
        o = [obs]
        for _ in range(5):
            o.append(env.step(np.zeros(2, dtype=np.float32))[0])
        bias_envs[i].o = np.array(o)
    # same noise stream: the signals differ by the offset alone
    assert np.allclose(bias_envs[1].o[:, 3] - bias_envs[0].o[:, 3], 0.3 / G_MPS2, atol=1e-6)
    assert bias_envs[1].measurements().accel_mps2 - bias_envs[0].measurements().accel_mps2 == pytest.approx(0.3)
    assert np.allclose(np.subtract(fed[1], fed[0]), 0.3)
    assert np.array_equal(bias_envs[1].o[:, [0, 1, 4, 5]], bias_envs[0].o[:, [0, 1, 4, 5]])


@pytest.mark.parametrize("bound", [False, True])
def test_bosch_with_observer_speed_and_offset_on_snow_and_ice(bound):
    """+0.1 m/s^2 unlearnt offset: Bosch ABS on the observer speed still stops near its
    usual 1.21-1.22 (before session 3's Bosch fix it did not stop on ice: a recovered wheel
    stayed at the low hold pressure), with or without the observer's upper bound."""
    from envs.abs import run_episode
    from tirenet.control.abs import BoschABS

    for surface, limit in (("packed_snow", 1.26), ("ice", 1.26)):
        env = ABSEnv(surface=surface, speed_signal="observer", accel_bias_mps2=0.1, max_time_s=40.0,
                     observer_speed_bound=bound)
        assert (env.config["observer_speed_bound"]) is bound
        r = run_episode(env, BoschABS(env.params, re_m=env.re_m), seed=0)
        assert r["stopped"] and r["ratio"] < limit, (surface, r["ratio"])
    with pytest.raises(ValueError, match="observer_speed_bound"):
        ABSEnv(observer_speed_bound="yes")


def test_bosch_reapplies_after_a_recovery_without_reaching_plus_a():
    """HOLD_LOW -> REAPPLY once the wheel is stable again, also when it decelerates with the
    car (requiring acc > 0 left it at the low pressure for the rest of the stop)."""
    from tirenet.control.abs import BoschABS, Measurements, Phase
    from tirenet.vehicle import VehicleParams

    re = 0.3
    ctl = BoschABS(VehicleParams(), re_m=re)
    ctl.reset()
    ctl.phase = [Phase.HOLD_LOW, Phase.HOLD_LOW]
    ctl._p_hold[:] = 0.5e6
    v, t = 20.0, 0.0
    for _ in range(20):            # wheels at 2 % slip, decelerating with the car at 3 m/s^2
        m = Measurements(t, np.full(2, 0.98 * v / re), v, -3.0, np.full(2, 0.5e6), 0.3)
        p = ctl.act(m)
        t += 0.01
        v -= 0.03
    assert ctl.phase[0] is Phase.REAPPLY and ctl.phase[1] is Phase.REAPPLY
    assert np.all(p > 0.5e6)


def test_bad_action():
    env = ABSEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array([2.0, 0.0], dtype=np.float32))


def test_step_api_types_and_measurements():
    """The compiled step keeps the gym types; measurements() matches the observation."""
    env = ABSEnv(friction_info="oracle", surface="dry_asphalt", surface_after="ice", jump_at_m=5.0)
    obs, info = env.reset(seed=0)
    for _ in range(60):
        obs, r, te, tr, info = env.step([0.5, 0.5])          # a list is accepted too
        assert type(r) is float and type(te) is bool and type(tr) is bool
        assert isinstance(info["slip"], np.ndarray) and info["slip"].shape == (2,)
        m = env.measurements()
        assert obs[2] == np.float32(m.speed_mps / env.v0_mps)
        assert obs[6] == np.float32(m.mu) and info["mu_info"] == m.mu
    assert info["surface"] == "ice" and m.mu == info["oracle_mu"][1]


def test_stepping_past_the_noise_block():
    env = ABSEnv(max_time_s=0.05)
    env.reset(seed=0)
    for _ in range(20):                                       # beyond max_time_s: more noise
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert env.observation_space.contains(obs)


def test_observer_speed_signal_on_ice_with_oracle_friction_aware_abs():
    """Both axles slip for the whole ice stop: the observer must not follow them down."""
    from envs.abs import run_episode
    from tirenet.control.abs import FrictionAwareABS

    env = ABSEnv(surface="ice", friction_info="oracle", speed_signal="observer", max_time_s=40.0)
    r = run_episode(env, FrictionAwareABS(env.params, re_m=env.re_m), seed=0)
    assert r["stopped"]
    assert r["ratio"] < 1.05                     # was 1.353 with 7.7 s locked
    assert r["locked_time_s"] < 0.5


def test_observer_speed_signal_tracks_the_car_without_reading_its_speed():
    """speed_signal="observer": the speed observer (wheel speeds, accelerometer, pressures)."""
    from tirenet.control.abs import FrictionAwareABS

    env = ABSEnv(surface="wet_asphalt", friction_info="estimated", speed_signal="observer")
    ctrl = FrictionAwareABS(env.params, re_m=env.re_m)
    env.reset(seed=1)
    ctrl.reset()
    errs = []
    done = False
    while not done:
        p = ctrl.act(env.measurements())
        _, _, te, tr, info = env.step(env.pressure_to_action(np.clip(p, 0.0, env.p_max)))
        done = te or tr
        if info["speed_mps"] > 5.0:
            errs.append(env.measurements().speed_mps / info["speed_mps"] - 1.0)
    assert te and len(errs) > 50
    assert np.sqrt(np.mean(np.square(errs))) < 0.03
    with pytest.raises(ValueError, match="speed_signal"):
        ABSEnv(speed_signal="radar")


def test_cmbs_estimated_mode_passes_check_env_and_is_deterministic():
    """The intelligent-tire friction of CMBS-v0 draws its signal from ``np_random``."""
    cfg = {"config": {"friction_info": "estimated", "surface": "ice"}}
    check_env(gym.make("tirenet/CMBS-v0", **cfg).unwrapped, skip_render_check=True)
    _assert_same(_rollout("tirenet/CMBS-v0", steps=20, **cfg), _rollout("tirenet/CMBS-v0", steps=20, **cfg))
