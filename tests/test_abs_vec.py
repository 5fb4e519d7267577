"""The batched ABS env (envs.abs_vec.ABSVecEnv) as an SB3 VecEnv, against ABS-v0."""

import numpy as np
import pytest
from _extras import require_train

require_train(("stable_baselines3",), module_level=True)

# imported after the skip on purpose: envs.abs_vec imports stable_baselines3
from envs.abs import ABSEnv  # noqa: E402
from envs.abs_vec import ABSVecEnv  # noqa: E402
from tirenet.truth import scoring  # noqa: E402
from tirenet.vehicle import VehicleParams  # noqa: E402

COND = dict(surface="dry_asphalt", surface_after="packed_snow", jump_at_m=12.0, v0_kmh=90.0, mass_kg=1650.0)


def _sampler(rng, i):
    if i == 3:
        return COND
    return dict(surface="wet_asphalt", v0_kmh=float(rng.uniform(50, 100)), mass_kg=float(rng.uniform(1300, 1700)))


@pytest.mark.parametrize("mode", ["none", "oracle"])
def test_vehicle_reproduces_single_env(mode):
    venv = ABSVecEnv(6, sampler=_sampler, speed_noise_mps=0.0, accel_noise_mps2=0.0,
                     friction_info=mode, seed=1, max_mass_kg=1700.0)
    single = ABSEnv(surface="dry_asphalt", surface_after="packed_snow", jump_at_m=12.0, v0_kmh=90.0,
                    vehicle=VehicleParams(mass_kg=1650.0), speed_noise_mps=0.0, accel_noise_mps2=0.0,
                    friction_info=mode)
    o1, _ = single.reset(seed=0)
    ov = venv.reset()
    np.testing.assert_array_equal(o1, ov[3])
    rng = np.random.default_rng(5)
    with scoring():                    # the single env's simulator is truth
        sv = single.vehicle
    vv = venv.vehicle
    for _ in range(2000):
        a = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        o1, r1, te, tr, info = single.step(a[3])
        ov, rv, dv, iv = venv.step(a)
        obs = iv[3]["terminal_observation"] if dv[3] else ov[3]
        np.testing.assert_allclose(o1, obs, rtol=0, atol=1e-9)
        assert abs(r1 - float(rv[3])) < 1e-5 * max(1.0, abs(r1))        # float32 rewards
        assert dv[3] == (te or tr)
        if te or tr:
            assert iv[3]["stopping_distance_m"] == pytest.approx(info["stopping_distance_m"], abs=1e-9)
            assert iv[3]["TimeLimit.truncated"] == (tr and not te)
            break
        for name in ("x_m", "vx_mps", "ax_mps2", "t_s"):
            assert abs(getattr(sv, name)[0] - getattr(vv, name)[3]) <= 1e-9
        np.testing.assert_allclose(sv.omega_radps[0], vv.omega_radps[3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(sv.pressure_pa[0], vv.pressure_pa[3], rtol=1e-12, atol=1e-6)
    assert te
    # the bound of the episode is ABS-v0's
    venv2 = ABSVecEnv(6, sampler=_sampler, seed=1, max_mass_kg=1700.0)
    venv2.reset()
    assert venv2.bound(3) == pytest.approx(info["bound_m"], rel=1e-12)


def test_autoreset_spaces_and_seeding():
    def run(seed):
        venv = ABSVecEnv(16, seed=seed, jump_prob=0.5, mass_kg=(1300.0, 1800.0), friction_info="oracle",
                         surfaces=("dry_asphalt", "wet_asphalt"), v0_kmh=(30.0, 60.0))
        obs = venv.reset()
        assert obs.shape == (16, 10) and obs.dtype == np.float32
        out, n_done = [obs], 0
        for _ in range(400):
            obs, r, d, infos = venv.step(np.ones((16, 2), dtype=np.float32))   # full braking
            assert r.shape == (16,) and d.dtype == bool and len(infos) == 16
            for i in np.flatnonzero(d):
                term = infos[i]["terminal_observation"]
                assert venv.observation_space.contains(term)
                assert np.isfinite(infos[i]["stopping_distance_m"]) or infos[i]["TimeLimit.truncated"]
                assert obs[i, 2] > 0.5          # a fresh episode at speed
                n_done += 1
            assert all(venv.observation_space.contains(o) for o in obs)
            out.append(obs)
        assert n_done > 16
        return np.array(out), [c["surface"] for c in venv.conditions]

    a, sa = run(3)
    b, sb = run(3)
    c, _ = run(4)
    np.testing.assert_array_equal(a, b)
    assert sa == sb and not np.array_equal(a, c)


def test_bad_inputs():
    with pytest.raises(ValueError):
        ABSVecEnv(4, friction_info="guessed")
    for bad in (dict(speed_signal="gps"), dict(sensors="lidar"), dict(estimator_change_points=2),
                dict(estimator_change_points=True)):
        with pytest.raises(ValueError):
            ABSVecEnv(4, friction_info="estimated", **bad)
    with pytest.raises(ValueError):
        ABSVecEnv(4, surfaces=("tarmac",))
    venv = ABSVecEnv(4, seed=0)
    venv.reset()
    with pytest.raises(ValueError):
        venv.step(np.full((4, 2), 2.0, dtype=np.float32))
    with pytest.raises(ValueError):
        venv.step(np.zeros((3, 2), dtype=np.float32))


def test_accel_bias_shared_with_the_single_env():
    """The offset lives in the shared kernel: both envs support it alike."""
    with pytest.raises(ValueError, match="accel_bias_mps2"):
        ABSVecEnv(2, accel_bias_mps2=float("nan"))
    obs = []
    for b in (0.0, -0.2):
        venv = ABSVecEnv(3, seed=1, accel_bias_mps2=b)
        venv.reset()
        venv.step_async(np.zeros((3, 2), dtype=np.float32))
        obs.append(venv.step_wait()[0])
    assert np.allclose(obs[1][:, 3] - obs[0][:, 3], -0.2 / 9.81, atol=1e-4)
    assert np.array_equal(obs[1][:, :3], obs[0][:, :3])


def test_sb3_vecenv_checks_and_ppo_smoke():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    venv = VecMonitor(VecCheckNan(ABSVecEnv(16, seed=0, jump_prob=0.3), raise_exception=True))
    assert venv.get_attr("render_mode") == [None] * 16
    assert venv.env_is_wrapped(object) == [False] * 16
    obs = venv.reset()
    assert venv.observation_space.contains(obs[0]) and venv.action_space.shape == (2,)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    act, _ = model.predict(obs, deterministic=True)
    assert act.shape == (16, 2)


# -- estimated friction, observer and car sensors inside the batched kernel -----------------
_EST = dict(friction_info="estimated", speed_signal="observer", sensors="car",
            estimator_change_points=20)


def _est_cases():
    from tirenet.vehicle.plants import plant_for_seed
    return [
        ("dry_asphalt", None, None, None, 100.0),
        ("dry_asphalt", "packed_snow", 15.0, None, 90.0),
        ("wet_asphalt", None, None, plant_for_seed(1003), 110.0),
    ]


@pytest.mark.parametrize("case", range(3))
def test_estimated_mode_reproduces_single_env(case):
    """Each car of the batched estimated mode (observer speed, car sensors, change detection)
    is ABS-v0's episode for the same seed and plant, to 1e-9 relative: a uniform surface, a
    jump, a population plant; four seeds per case."""
    surface, after, at, plant, v0 = _est_cases()[case]
    seeds = [1000, 1001, 1002, 1003]

    def sampler(rng, i):
        return dict(surface=surface, surface_after=after, jump_at_m=at, v0_kmh=v0, seed=seeds[i])

    venv = ABSVecEnv(4, sampler=sampler, plant=plant, **_EST)
    singles = [ABSEnv(surface=surface, surface_after=after, jump_at_m=at, v0_kmh=v0, plant=plant,
                      **_EST) for _ in seeds]
    obs1 = [e.reset(seed=s)[0] for e, s in zip(singles, seeds)]
    ov = venv.reset()
    for i in range(4):
        np.testing.assert_allclose(ov[i], obs1[i], rtol=1e-9, atol=0)
    rng = np.random.default_rng(case)
    alive = [True] * 4
    n_valid = 0
    for _ in range(3000):
        a = rng.uniform(-0.2, 1.0, (4, 2)).astype(np.float32)
        ov, rv, dv, iv = venv.step(a)
        for i, env in enumerate(singles):
            if not alive[i]:
                continue
            o1, r1, te, tr, info = env.step(a[i])
            obs = iv[i]["terminal_observation"] if dv[i] else ov[i]
            np.testing.assert_allclose(obs, o1, rtol=1e-9, atol=1e-12)
            assert abs(r1 - float(rv[i])) <= 1e-6 * max(1.0, abs(r1))       # float32 rewards
            if not dv[i]:          # (a finished car's out row holds its next episode's start)
                out = venv._out.reshape(4, -1)[i]      # friction, speed signal, wheels, pressures
                np.testing.assert_allclose(out[[9, 12, 14, 15, 16, 17]],
                                           np.array(env._o)[[9, 12, 14, 15, 16, 17]], rtol=1e-9,
                                           atol=1e-9)
                # what the learned ABS trains on (estimate_flags) is what it sees deployed
                # (ABS-v0's info, from the scalar estimator)
                fv, fs = venv.estimate_flags()
                assert bool(fv[i]) == bool(info["mu_valid"])
                assert (fs[i] == info["mu_std"] or
                        abs(fs[i] - info["mu_std"]) <= 1e-9 * max(1.0, abs(info["mu_std"])))
            n_valid += bool(env.measurements().mu_valid)
            assert dv[i] == (te or tr)
            if te or tr:
                assert iv[i]["stopping_distance_m"] == pytest.approx(info["stopping_distance_m"], rel=1e-9)
                alive[i] = False
        if not any(alive):
            break
    assert not any(alive)
    assert n_valid > 0              # the estimator produced valid estimates along the way


@pytest.mark.parametrize("kernel", ["measure_kernel_car", "measure_kernel"])
def test_estimated_kernel_reads_no_truth(monkeypatch, kernel):
    """Firewall of the batched measurement stage: at every step the compiled car
    sensors (``measure_kernel_car``; ideal sensors: ``measure_kernel``), observer and
    estimator feed give the same result with every truth entry of the step's output (true
    distance, speed, slip, road segment, stop, lock) replaced by NaN, and the feed uses the
    nominal car, not the plant (population plant, other mass)."""
    import envs._abs_meas as AM
    from envs.abs import O_LOCKED, O_REWARD, O_SEG, O_SLIP, O_STOPT, O_STOPX, O_TERM, O_TRUNC, O_V, O_X
    from envs.abs import _feed_params
    from tirenet.vehicle.plants import plant_for_seed

    truth_rows = [O_REWARD, O_TERM, O_TRUNC, O_X, O_V, O_SLIP, O_SLIP + 1, O_SEG, O_STOPX, O_STOPT,
                  O_LOCKED]
    real = getattr(AM, kernel)
    car_sensors = kernel == "measure_kernel_car"
    i_ef = 14 if car_sensors else 13                      # est_ef among the per-car arguments
    fed = []

    def checked(*a):
        head, (out, obs), rest = a[:10], a[10:12], a[12:]
        gens = rest[3] if car_sensors else []
        states = [g.bit_generator.state for g in gens]
        out_p, obs_p = out.copy(), obs.copy()
        out_p.reshape(-1, 19)[:, truth_rows] = np.nan
        rest_p = [np.copy(x) if isinstance(x, np.ndarray) else x for x in rest]
        real(*head, out_p, obs_p, *rest_p)
        for g, st in zip(gens, states):
            g.bit_generator.state = st                    # the same draws for the real call
        before = rest[i_ef][:, 8].copy()                  # points in each estimator's window
        real(*a)
        fed.append(int(np.sum(rest[i_ef][:, 8] != before)))
        keep = [j for j in range(19) if j not in truth_rows]
        np.testing.assert_array_equal(out.reshape(-1, 19)[:, keep], out_p.reshape(-1, 19)[:, keep])
        np.testing.assert_array_equal(obs, obs_p)
        for x, y in zip(rest, rest_p):
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y)

    monkeypatch.setattr(AM, kernel, checked)
    plant = plant_for_seed(1002)
    assert plant.mass_factor != 1.0
    opts = dict(_EST) if car_sensors else {**_EST, "sensors": "ideal"}
    venv = ABSVecEnv(3, seed=3, plant=plant, v0_kmh=100.0, surfaces=("packed_snow",), **opts)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(60):
        venv.step(rng.uniform(-0.9, -0.3, (3, 2)).astype(np.float32))
    assert sum(fed) > 100                                 # the feed ran (points added)
    for i in range(3):
        np.testing.assert_array_equal(venv._m.feed_p[i],
                                      _feed_params(venv._nominal_car(venv.conditions[i])))


def test_measurement_stage_output_layout_is_the_envs():
    """envs._abs_meas repeats the output-row indices of envs.abs (to stay free of
    gymnasium); they must be the same rows."""
    import envs._abs_meas as AM
    from envs import abs as A

    assert (AM._O_T, AM._O_MU, AM._O_VMEAS, AM._O_AMEAS, AM._O_W, AM._O_P, AM._N_OUT) == (
        A.O_T, A.O_MU, A.O_VMEAS, A.O_AMEAS, A.O_W, A.O_P, A.N_OUT)
