"""Rule-based ABS controllers in the ABS env, against the physical bound."""

import numpy as np
import pytest

from envs.abs import ABSEnv, run_episode
from tirenet.control import BoschABS, FrictionAwareABS


class FullLock:
    """Full pressure on both axles (no ABS)."""

    def __init__(self, p: float) -> None:
        self.p = p

    def reset(self) -> None:
        pass

    def act(self, m):
        return np.full(2, self.p)


def _run(ctrl: str, **kw):
    env = ABSEnv(**kw)
    re = env.re_m
    c = {"fa": FrictionAwareABS(env.params, re_m=re), "bosch": BoschABS(env.params, re_m=re),
         "lock": FullLock(env.p_max)}[ctrl]
    return run_episode(env, c, seed=0)


def test_friction_aware_oracle_dry_near_bound_and_beats_lockup():
    fa = _run("fa", friction_info="oracle")
    lock = _run("lock")
    print(f"dry: friction-aware/oracle ratio {fa['ratio']:.3f}, lock-up {lock['ratio']:.3f}")
    assert fa["stopped"] and fa["ratio"] < 1.10
    assert fa["stopping_distance_m"] < lock["stopping_distance_m"]
    assert fa["ratio"] > 0.97  # the bound is (nearly) a bound


def test_bosch_dry_no_long_lock():
    r = _run("bosch")
    print(f"dry: Bosch ratio {r['ratio']:.3f}, locked {r['locked_time_s']:.2f} s")
    assert r["stopped"] and r["locked_time_s"] < 0.1 and r["ratio"] < 1.35


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "packed_snow"])
def test_bosch_beats_locked_wheels(surface):
    b, lock = _run("bosch", surface=surface), _run("lock", surface=surface, max_time_s=20.0)
    print(f"{surface}: Bosch {b['stopping_distance_m']:.1f} m, locked {lock['stopping_distance_m']:.1f} m")
    assert b["stopping_distance_m"] < 0.95 * lock["stopping_distance_m"]


CASES = {
    "dry": dict(surface="dry_asphalt"),
    "wet": dict(surface="wet_asphalt"),
    "snow": dict(surface="packed_snow"),
    "jump dry->snow@15m": dict(surface="dry_asphalt", surface_after="packed_snow", jump_at_m=15.0),
    "jump snow->dry@15m": dict(surface="packed_snow", surface_after="dry_asphalt", jump_at_m=15.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_report_ratios(case):
    kw = CASES[case]
    rows = {"bosch": _run("bosch", **kw)}
    for mode in ("none", "oracle", "estimated"):
        rows[f"fa/{mode}"] = _run("fa", friction_info=mode, **kw)
    print(f"{case}: " + ", ".join(f"{k} {v['ratio']:.3f} (lock {v['locked_time_s']:.2f}s)"
                                  for k, v in rows.items()))
    for v in rows.values():
        assert v["stopped"] and v["ratio"] > 0.97
    assert rows["fa/oracle"]["ratio"] < rows["bosch"]["ratio"]


def test_controllers_use_measurements_only():
    env = ABSEnv(friction_info="estimated")
    env.reset(seed=0)
    m = env.measurements()
    assert set(vars(m)) == {"time_s", "wheel_speed_radps", "speed_mps", "accel_mps2", "pressure_pa", "mu",
                            "wheel_speed_time_s", "mu_valid", "mu_std"}
    assert m.wheel_speed_time_s is None and m.mu_valid is False and m.mu_std == float("inf")
    for c in (FrictionAwareABS(env.params, re_m=env.re_m), BoschABS(env.params, re_m=env.re_m)):
        p = c.act(m)
        assert p.shape == (2,) and np.all((p >= 0) & (p <= env.p_max))


def _fa_trace(ctrl, env, seed=0, t_max=None):
    """Commands and measured pressures of one stop (env loop as the ABS bench)."""
    env.reset(seed=seed)
    ctrl.reset()
    t, cmd, pm = [], [], []
    done = False
    while not done:
        m = env.measurements()
        p = ctrl.act(m)
        t.append(m.time_s)
        cmd.append(p.copy())
        pm.append(np.asarray(m.pressure_pa, float).copy())
        _, _, term, trunc, _ = env.step(env.pressure_to_action(np.clip(p, 0.0, env.p_max)))
        done = term or trunc or (t_max is not None and m.time_s >= t_max)
    return np.array(t), np.array(cmd), np.array(pm)


def test_friction_aware_probe_off_by_default_gives_identical_commands():
    env = ABSEnv(surface="packed_snow", friction_info="oracle", speed_signal="observer",
                 accel_bias_mps2=0.1)
    re = env.re_m
    base = FrictionAwareABS(env.params, re_m=re)
    off = FrictionAwareABS(env.params, re_m=re, probe_interval_s=None, probe_duration_s=0.3,
                           probe_slip_fraction=0.0)
    _, c0, _ = _fa_trace(base, env)
    _, c1, _ = _fa_trace(off, env)
    assert base.probe_interval_s is None and off.probe_times == []
    np.testing.assert_array_equal(c0, c1)


def test_friction_aware_probe_drops_rear_pressure_at_the_interval_and_resumes():
    env = ABSEnv(surface="ice", friction_info="oracle", speed_signal="observer",
                 accel_bias_mps2=0.1)
    ctrl = FrictionAwareABS(env.params, re_m=env.re_m, probe_interval_s=0.5,
                            probe_duration_s=0.1, probe_slip_fraction=0.0)
    ref = FrictionAwareABS(env.params, re_m=env.re_m)
    t, cmd, pm = _fa_trace(ctrl, env, t_max=3.0)
    _, cref, _ = _fa_trace(ref, env, t_max=3.0)
    starts = np.array(ctrl.probe_times)
    assert starts.size >= 4
    assert starts[0] >= 0.5 - 1e-9                       # never in the first cycle
    assert np.all(np.diff(starts) >= 0.5 + 0.1 - 1e-6)   # interval counted from the probe's end
    # before the first probe: the same commands as without a probe
    k0 = int(np.searchsorted(t, starts[0] - 1e-9))
    np.testing.assert_array_equal(cmd[:k0], cref[:k0])
    for ts in starts[:4]:
        k = int(np.searchsorted(t, ts - 1e-9))
        during = (t >= ts - 1e-9) & (t < ts + 0.1 - 1e-9)
        assert np.all(cmd[during, 1] == 0.0)              # rear released
        assert np.all(cmd[during, 0] > 0.3e6)             # front keeps braking
        assert pm[during, 1].min() < 0.3e6                # below the observer's braked threshold
        after = int(np.searchsorted(t, ts + 0.1 - 1e-9))
        assert cmd[after, 1] > 0.3e6                      # resumes at once
        assert cmd[k - 1, 1] > 0.3e6


def test_friction_aware_probe_not_below_min_speed_and_drift_rule_skips_dry():
    env = ABSEnv(surface="dry_asphalt", friction_info="oracle", speed_signal="observer")
    ctrl = FrictionAwareABS(env.params, re_m=env.re_m, probe_interval_s=0.5)
    _fa_trace(ctrl, env, t_max=2.0)
    assert ctrl.probe_times == []                         # dry: the drift rule is not due
    ctrl = FrictionAwareABS(env.params, re_m=env.re_m, probe_interval_s=0.5,
                            probe_min_speed_mps=100.0, probe_slip_fraction=0.0)
    _fa_trace(ctrl, env, t_max=2.0)
    assert ctrl.probe_times == []
    with pytest.raises(ValueError):
        FrictionAwareABS(env.params, re_m=env.re_m, probe_interval_s=0.0)
