"""One cell of an evaluation matrix, run by the serial benches' own per-episode code.

This module is the adapter between the sweep engine and the benches
(:mod:`tirenet.bench.abs_eval`, :mod:`tirenet.bench.esc_eval`, :mod:`tirenet.bench.cmbs`):
each ``_*_cell`` function builds the environment and the controller of one case exactly
as the serial ``run_*_eval`` loop does and runs one episode with the bench's own episode
function, so that a sweep cell and the same case of ``tirenet eval`` give bit-identical
numbers (``tests/test_sweep.py`` checks it). The benches themselves are not edited; if a
bench changes how it builds a case, the identity test says so.

The axes of each bench, their defaults and their checks are declared here (:data:`BENCHES`);
:mod:`tirenet.sweep.config` validates a YAML file against them.

Plants (``plant`` axis): ``"population"`` (the default, as the benches) is the population
plant of the cell's seed (:func:`tirenet.vehicle.plants.plant_for_seed`), an integer the
plant of that population seed, ``"nominal"`` the exact model; the plant is passed as the environment option
``plant`` (a :class:`~tirenet.vehicle.plants.Plant`), as the serial benches do.
"""

from __future__ import annotations

import json
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tirenet.errors import InputError

__all__ = ["AxisSpec", "BenchSpec", "BENCHES", "run_cell", "cell_checkpoint", "flatten_metrics"]

# -- axis value checks ------------------------------------------------------------------------


def _str_in(choices: Callable[[], Sequence[str]]) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        ok = tuple(choices())
        if not isinstance(v, str) or v not in ok:
            raise InputError(f"must be one of {list(ok)}, got {v!r}")
        return v
    return check


def _seed(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise InputError(f"a seed must be an integer >= 0, got {v!r}")
    return int(v)


def _plant(v: Any) -> str | int:
    if v in ("nominal", "population"):
        return str(v)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise InputError(f"a plant is 'nominal', 'population' (the plant of the cell's seed) or a "
                         f"population seed (integer >= 0), got {v!r}")
    return int(v)


def _finite(lo: float | None = None, hi: float | None = None) -> Callable[[Any], float]:
    def check(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f" in [{lo:g}, {hi:g}]" if lo is not None and hi is not None else ""
            raise InputError(f"must be a finite number{rng}, got {v!r}")
        return float(v)
    return check


def _surfaces() -> Sequence[str]:
    from tirenet.tire.surfaces import SURFACES

    return tuple(SURFACES)


def _abs_case(v: Any) -> str:
    if not isinstance(v, str):
        raise InputError(f"a case is a surface name or 'before->after', got {v!r}")
    known = _surfaces()
    parts = v.split("->")
    if len(parts) > 2 or any(p not in known for p in parts):
        raise InputError(f"a case is a catalogue surface or 'before->after' of two (known: {', '.join(known)}), "
                         f"got {v!r}")
    return v


_ABS_RULE_BASED = ("bosch", "friction_aware", "locked")


def _abs_controller(v: Any) -> str:
    if isinstance(v, str) and v in _ABS_RULE_BASED:
        return v
    if isinstance(v, str) and v.startswith("learned:"):
        folder = Path(v[len("learned:"):])
        if not (folder / "card.json").is_file():
            raise InputError(f"learned controller {v!r}: no card.json in {str(folder)!r}")
        return v
    raise InputError(f"must be one of {list(_ABS_RULE_BASED)} or 'learned:CHECKPOINT_DIR', got {v!r}")


def _friction_modes() -> Sequence[str]:
    from tirenet.friction_info import FRICTION_MODES

    return FRICTION_MODES


def _report_seeds() -> tuple[int, ...]:
    from tirenet.seeds import REPORT_SEEDS

    return REPORT_SEEDS


def _esc_controllers() -> Sequence[str]:
    from tirenet.control.esc import CONTROLLERS

    return tuple(CONTROLLERS) + ("aware_estimated",)


def _esc_amplitudes() -> tuple[float, ...]:
    from tirenet.bench.esc_eval import AMPLITUDE_FACTORS

    return tuple(AMPLITUDE_FACTORS)


def _cmbs_scenarios() -> Sequence[str]:
    from tirenet.bench.cmbs import SCENARIOS

    return tuple(name for name, _ in SCENARIOS)


@dataclass(frozen=True)
class AxisSpec:
    """One axis of a bench's matrix.

    Attributes
    ----------
    default : callable
        Returns the values used when the YAML file leaves the axis out.
    check : callable
        Returns the normalised value or raises :class:`~tirenet.errors.InputError`.
    doc : str
        What the values mean (shown in errors).
    """

    default: Callable[[], Sequence[Any]]
    check: Callable[[Any], Any]
    doc: str


@dataclass(frozen=True)
class BenchSpec:
    """A bench that a sweep can run: its axes, fixed options, environment and cell runner."""

    env: str
    axes: Mapping[str, AxisSpec]
    run: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]]
    options: Mapping[str, Callable[[Any], Any]] = field(default_factory=dict)
    normalize: Callable[[dict[str, Any]], dict[str, Any]] = staticmethod(lambda c: c)


# -- plants ------------------------------------------------------------------------------------


def _plant_of(cell: dict[str, Any]) -> Any:
    """The cell's :class:`~tirenet.vehicle.plants.Plant` (the benches' own choice per seed)."""
    from tirenet.vehicle.plants import bench_plant, plant_for_seed

    p = cell.get("plant", "population")
    return plant_for_seed(int(p)) if isinstance(p, int) else bench_plant(p, int(cell["seed"]))


def _plant_option(cell: dict[str, Any]) -> dict[str, Any]:
    p = _plant_of(cell)
    return {} if p.is_nominal else {"plant": p}


# -- the cells ----------------------------------------------------------------------------------


def _abs_normalize(cell: dict[str, Any]) -> dict[str, Any]:
    """Bosch-style and locked wheels use no friction information (the serial bench runs them
    once, with ``friction_info="none"``); a learned policy uses its card's."""
    c = cell["controller"]
    if c in ("bosch", "locked"):
        return {**cell, "friction_info": "none"}
    if c.startswith("learned:"):
        card = json.loads((Path(c[len("learned:"):]) / "card.json").read_text())
        return {**cell, "friction_info": str(card.get("friction_info", "none"))}
    return cell


_ABS_STOPS_MAX = 8
"""ABS cell groups whose (env, controller) a worker process keeps (:data:`_ABS_STOPS`)."""

_ABS_STOPS: OrderedDict[tuple, tuple[Any, Any]] = OrderedDict()
"""Per process: the env and controller of the latest ABS cell groups (case, speed, friction
mode, sensors, controller, plant axis), reused by the next cell of the same group, the seeds of one
group as :func:`tirenet.bench.abs_eval.run_abs_eval` runs them in one env and controller
(``env.reset(seed, plant)`` and ``ctrl.reset()`` start every stop afresh, so the numbers are
those of the serial bench); building them again per cell made the sweep slower than the
serial bench (BENCHMARKS.md, "sweep eval, session 11"). The oldest is closed past
:data:`_ABS_STOPS_MAX`."""


def _abs_stop(cell: dict[str, Any]) -> tuple[Any, Any]:
    """The (env, controller) of ``cell``'s group, built or reused (:data:`_ABS_STOPS`)."""
    from tirenet.bench import abs_eval as ae
    from tirenet.bench.envs import make_env

    key = (cell["case"], float(cell["v0_kmh"]), cell["friction_info"], cell["speed_signal"],
           float(cell["accel_bias_mps2"]), cell["sensors"], cell["controller"], cell.get("plant", "population"))
    hit = _ABS_STOPS.pop(key, None)
    if hit is None:
        surf, _, after = cell["case"].partition("->")
        kw: dict[str, Any] = {} if not after else {"surface_after": after, "jump_at_m": ae.JUMP_AT_M}
        env_options = {**ae.ENV_DEFAULTS, "speed_signal": cell["speed_signal"],
                       "accel_bias_mps2": cell["accel_bias_mps2"], "sensors": cell["sensors"]}
        env = make_env("ABS", v0_kmh=float(cell["v0_kmh"]), surface=surf,
                       friction_info=cell["friction_info"], **kw, **env_options)
        name = cell["controller"]
        if name.startswith("learned:"):
            from tirenet.control.learned import LearnedABS, OnnxPolicy

            ctrl = LearnedABS(OnnxPolicy(name[len("learned:"):]), env)
        else:
            ctrl = ae._controller(name, env)
        hit = (env, ctrl)
    _ABS_STOPS[key] = hit                    # the newest last
    while len(_ABS_STOPS) > _ABS_STOPS_MAX:
        _ABS_STOPS.popitem(last=False)[1][0].close()
    return hit


def _abs_cell(cell: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """One stop of :func:`tirenet.bench.abs_eval.run_abs_eval` (same env, controller, episode)."""
    from tirenet.bench import abs_eval as ae

    env, ctrl = _abs_stop(cell)
    plant = _plant_of(cell)
    row = ae._episode(env, ctrl, int(cell["seed"]), False, None if plant.is_nominal else plant)
    row.pop("plant", None)                   # the plant axis names it
    return row


def _esc_cell(cell: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """One sine-with-dwell run of :func:`tirenet.bench.esc_eval.run_esc_eval`."""
    from tirenet.bench.envs import make_env
    from tirenet.bench.esc_eval import esc_case_row
    from tirenet.control.esc import make_controller

    c = cell["controller"]
    mode = {"aware": "oracle", "aware_estimated": "estimated"}.get(c, "none")
    af = cell["amplitude_factor"]
    env = make_env("ESC", surface=cell["surface"], amplitude_factor=float(af), friction_info=mode,
                   first_lobe=cell["first_lobe"], plant=_plant_of(cell), sensors=cell["sensors"])
    # the controller is calibrated on the nominal car and tire, as in the bench
    ctl = make_controller("aware" if c == "aware_estimated" else c, env.reference, p_max_pa=env.p_max,
                          rolling_radius_m=env.nominal_rolling_radius_m)
    t0 = time.perf_counter()
    info = env.run_controller(ctl, seed=int(cell["seed"]))
    row = esc_case_row(cell["surface"], c, af, env, info, time.perf_counter() - t0)
    for k in ("surface", "controller", "first_lobe", "amplitude_factor", "runtime_s"):
        row.pop(k)
    return row


def _cmbs_classifier(options: dict[str, Any]) -> str:
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN

    return str(options.get("classifier") or DEFAULT_SURFACE_CNN)


def _cmbs_cell(cell: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """One scenario and friction mode of :func:`tirenet.bench.cmbs.run_cmbs_eval`."""
    from tirenet.bench.cmbs import SCENARIOS
    from tirenet.bench.envs import make_env
    from tirenet.control.cmbs import CMBSController

    cfg: dict[str, Any] = next(dict(c) for name, c in SCENARIOS if name == cell["scenario"])
    mode = cell["friction_info"]
    extra = {"classifier": str(options["classifier"])} if options.get("classifier") and mode == "estimated" else {}
    env = make_env("CMBS", config={**cfg, "friction_info": mode, **extra}, **_plant_option(cell))
    info = env.run_controller(CMBSController(), seed=int(cell["seed"]))
    info.pop("trace", None)
    return info


def _path(v: Any) -> str:
    if not isinstance(v, str) or not (Path(v) / "card.json").is_file():
        raise InputError(f"must be a checkpoint folder with a card.json, got {v!r}")
    return v


_SEED_AXIS = AxisSpec(_report_seeds, _seed, "sensor-noise seeds (default: the 20 report seeds 1000-1019)")
_PLANT_AXIS = AxisSpec(lambda: ("population",), _plant,
                       "'population' (default, as the benches: the cell seed's plant "
                       "plant_for_seed(seed)), 'nominal' (the exact model) or a population seed")

BENCHES: dict[str, BenchSpec] = {
    "abs": BenchSpec(
        env="ABS",
        axes={
            "case": AxisSpec(lambda: ("dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice",
                                      "dry_asphalt->packed_snow", "packed_snow->dry_asphalt"), _abs_case,
                             "a surface or a jump 'before->after' (jump at 15 m)"),
            "controller": AxisSpec(lambda: _ABS_RULE_BASED, _abs_controller,
                                   "bosch, friction_aware, locked or learned:CHECKPOINT_DIR"),
            "friction_info": AxisSpec(_friction_modes, _str_in(_friction_modes),
                                      "friction modes of the friction-aware ABS (others: 'none')"),
            "v0_kmh": AxisSpec(lambda: (100.0,), _finite(5.0, 400.0), "initial speed [km/h]"),
            "speed_signal": AxisSpec(lambda: ("observer",), _str_in(lambda: ("noisy_truth", "observer")),
                                     "observer (default, as the bench) or noisy_truth"),
            "sensors": AxisSpec(lambda: ("car",), _str_in(lambda: ("car", "ideal")),
                                "car (default, as the bench) or ideal"),
            "accel_bias_mps2": AxisSpec(lambda: (0.0,), _finite(-4.9, 4.9), "accelerometer offset [m/s^2]"),
            "seed": _SEED_AXIS,
            "plant": _PLANT_AXIS,
        },
        run=_abs_cell, normalize=_abs_normalize),
    "esc": BenchSpec(
        env="ESC",
        axes={
            "surface": AxisSpec(lambda: ("dry_asphalt", "packed_snow"), _str_in(_surfaces), "catalogue surface"),
            "controller": AxisSpec(_esc_controllers, _str_in(_esc_controllers), "ESC controller"),
            "first_lobe": AxisSpec(lambda: ("left", "right"), _str_in(lambda: ("left", "right")),
                                   "first steering lobe"),
            "amplitude_factor": AxisSpec(_esc_amplitudes, _finite(0.1, 20.0), "steering amplitude / A"),
            "sensors": AxisSpec(lambda: ("production",), _str_in(lambda: ("production", "ideal")),
                                "production (default, as the bench) or ideal"),
            "seed": _SEED_AXIS,
            "plant": _PLANT_AXIS,
        },
        run=_esc_cell),
    "cmbs": BenchSpec(
        env="CMBS",
        axes={
            "scenario": AxisSpec(_cmbs_scenarios, _str_in(_cmbs_scenarios), "CMBS scenario"),
            "friction_info": AxisSpec(_friction_modes, _str_in(_friction_modes), "friction mode"),
            "seed": _SEED_AXIS,
            "plant": _PLANT_AXIS,
        },
        run=_cmbs_cell, options={"classifier": _path}),
}
"""The benches a sweep can run (``bench:`` in the YAML file)."""


def cell_checkpoint(bench: str, cell: dict[str, Any], options: dict[str, Any]) -> str | None:
    """The ``card_sha256`` of the checkpoint a cell uses (None when it uses none)."""
    folder: str | None = None
    if bench == "abs" and str(cell["controller"]).startswith("learned:"):
        folder = cell["controller"][len("learned:"):]
    elif bench == "cmbs" and cell["friction_info"] == "estimated":
        folder = _cmbs_classifier(options)
    elif bench == "esc" and cell["controller"] == "aware_estimated":
        folder = None       # the vehicle-state estimator: no checkpoint
    if folder is None:
        return None
    card = json.loads((Path(folder) / "card.json").read_text())
    h = card.get("card_sha256")
    return None if h is None else str(h)


def flatten_metrics(d: Mapping[str, Any]) -> dict[str, Any]:
    """Scalars as they are (numpy scalars as Python's); lists and dicts as JSON text."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if hasattr(v, "item") and getattr(v, "ndim", 1) == 0:
            v = v.item()
        if v is None or isinstance(v, bool | int | float | str):
            out[k] = v
        else:
            out[k] = json.dumps(v, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    return out


def run_cell(bench: str, cell: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """The metrics of one cell (a flat dict), by the bench's per-episode code.

    Parameters
    ----------
    bench : {"abs", "esc", "cmbs"}
    cell : dict
        One value per axis of the bench (normalised by :mod:`tirenet.sweep.config`).
    options : dict
        The sweep's fixed options.
    """
    if bench not in BENCHES:
        raise InputError(f"unknown bench {bench!r}; known: {sorted(BENCHES)}")
    return flatten_metrics(BENCHES[bench].run(cell, options))
