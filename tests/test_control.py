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
    re = env.vehicle.re_m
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
    assert set(vars(m)) == {"time_s", "wheel_speed_radps", "speed_mps", "accel_mps2", "pressure_pa", "mu"}
    for c in (FrictionAwareABS(env.params, re_m=env.vehicle.re_m), BoschABS(env.params, re_m=env.vehicle.re_m)):
        p = c.act(m)
        assert p.shape == (2,) and np.all((p >= 0) & (p <= env.p_max))
