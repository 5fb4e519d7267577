"""Table 3 of the paper on Magic Formula data: friction utilisation needed by each estimator.

For each tire (a ``.tir`` file), friction level (MF friction scaling of a
catalogue surface) and method, an upward slip sweep of pure-slip Magic Formula
data (``n_points`` points from zero to ``sweep_beyond_peak`` times the slip at
the force peak, as a test ramp would) is corrupted with zero-mean white noise
and streamed into a real-time estimator one point at a time. The score is the
friction utilisation ``|F|/F_peak`` (for the moment method: of the lateral
force, as in the paper) at which the estimate enters the band
``|mu_hat/mu_true - 1| <= 0.1`` and stays in it until the end of the sweep
(post-peak points included); it is the running maximum of the utilisation up
to that point, i.e. the excitation the estimator needed. ``mu_true`` is the
peak of the Magic Formula curve divided by the load. ``None`` means the
estimate never settled inside the band.

Nothing the estimators see comes from the truth but the noisy samples (and,
for the moment methods, tire properties read from the ``.tir`` file: the
contact length or the zero-slip pneumatic trail, and the Magic Formula itself
for the friction-scale fit, which is then tested on a tire whose cornering
stiffness and trail differ from the file's).

Under mismatch (``Table3Config.model_tir_path``, ``Table3Config.plant_seed``;
``tirenet bench table3 --plant-tir A --model-tir B`` and ``--plants population``) the data
come from the *plant* tire (a ``.tir`` file, or the tire of a population plant
``plant_for_seed(seed).tire_model()``) at its FNOMIN, and every estimator keeps the
*model* (nominal) tire: the brush moment methods take their contact length and trail from
it, the Magic Formula estimators (:class:`~tirenet.estimation.MFEstimator`) fit its scale
factors.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from tirenet.estimation import MFEstimator, RealtimeEstimator
from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.surfaces import get_surface
from tirenet.tire.tir import SAMPLE_TIR_61

__all__ = [
    "Table3Config",
    "PAPER_TABLE3",
    "SweepData",
    "make_sweep",
    "score_utilization",
    "run_table3",
    "summarize",
    "format_table",
    "save_json",
]

_SIGNAL_ID = {"fx": 0, "fy": 1, "mz": 2}  # stable seeds (str hash() is salted per process)

PAPER_TABLE3 = {"fx": (70.0, 85.0), "fy": (85.0, 90.0), "mz": (35.0, 40.0)}
"""The paper's Table 3: utilisation [%] (high mu, low mu) needed for +/-10 %."""


@dataclass(frozen=True)
class Table3Config:
    """Settings of the Table 3 benchmark.

    Attributes
    ----------
    tir_path : str
        ``.tir`` file that generates the data.
    high_surface, low_surface : str
        Catalogue surfaces whose MF friction scaling gives the high and low
        friction cases (the paper scales the MF friction factors).
    fz_n : float or None
        Normal load [N]; None: the file's FNOMIN.
    noise_force_frac : float
        White-noise std of Fx and Fy as a fraction of ``fz`` (1 % by default).
    noise_mz_nm : float
        White-noise std of Mz [N*m].
    n_points : int
        Points per sweep.
    sweep_beyond_peak : float
        The sweep ends at this multiple of the slip at the force peak.
    seeds : tuple of int
        Noise realisations; figures are reported as the median and worst.
    window : int
        Real-time window length N.
    band : float
        Relative accuracy band (0.1 = the paper's +/-10 %).
    mismatch_lky, mismatch_ltr : float
        Cornering-stiffness and trail scalings of the *data* tire in the
        model-mismatch test of the Magic Formula friction-scale method (exact-model
        runs only).
    model_tir_path : str or None
        The estimators' (nominal) tire. None: ``tir_path`` itself, the exact-model run
        (the exact-model Table 3: the data's tire is the estimators'). Otherwise ``tir_path``
        is the plant that generates the data and every estimator keeps this tire.
    plant_seed : int or None
        If set, the data come from the tire of the population plant
        ``plant_for_seed(plant_seed)`` (``tir_path`` is then unused) and the estimators
        keep ``model_tir_path`` (default: the nominal tire).
    """

    tir_path: str = str(SAMPLE_TIR_61)
    high_surface: str = "dry_asphalt"
    low_surface: str = "packed_snow"
    fz_n: float | None = None
    noise_force_frac: float = 0.01
    noise_mz_nm: float = 1.0
    n_points: int = 400
    sweep_beyond_peak: float = 1.5
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    window: int = 200
    band: float = 0.10
    mismatch_lky: float = 0.85
    mismatch_ltr: float = 1.15
    model_tir_path: str | None = None
    plant_seed: int | None = None

    @property
    def exact_model(self) -> bool:
        """True when the estimators' tire is the data's (the exact-model Table 3)."""
        return self.plant_seed is None and (
            self.model_tir_path is None or Path(self.model_tir_path) == Path(self.tir_path))


@dataclass
class SweepData:
    """One noisy upward sweep and its truth (the truth is for scoring only)."""

    signal: str  # "fx", "fy" or "mz"
    slip: np.ndarray  # slip ratio [-] or slip angle [rad], shape (n,)
    measured: np.ndarray  # noisy Fx/Fy [N] or Mz [N*m], shape (n,)
    clean: np.ndarray  # noise-free values, shape (n,)
    utilization: np.ndarray  # |F|/F_peak of the force in the slip direction, shape (n,)
    fz_n: float
    mu_true: float  # peak friction of the force in the slip direction [-]
    aux_fy: np.ndarray | None = None  # noisy Fy beside an Mz sweep [N], shape (n,)


def _peak_slip(curve: Callable[[np.ndarray], np.ndarray], s_max: float) -> tuple[float, float]:
    grid = np.linspace(0.0, s_max, 20001)
    f = np.abs(curve(grid))
    k = int(np.argmax(f))
    return float(grid[k]), float(f[k])


def make_sweep(
    mf: MagicFormula,
    signal: str,
    mu_scale: float,
    fz_n: float,
    rng: np.random.Generator,
    cfg: Table3Config,
    data_tire: MagicFormula | None = None,
) -> SweepData:
    """Generate one noisy upward sweep of pure-slip Magic Formula data.

    Fx sweeps go to braking (negative slip ratio); Fy and Mz sweeps to positive
    slip angle. ``data_tire`` (default ``mf``) generates the data.
    """
    tire = data_tire or mf
    if signal == "fx":
        force = lambda s: tire.pure_fx(-s, fz_n, mu_scale=mu_scale)  # noqa: E731
        s_peak, f_peak = _peak_slip(force, 0.6)
        slip = -np.linspace(0.0, cfg.sweep_beyond_peak * s_peak, cfg.n_points)
        clean = tire.pure_fx(slip, fz_n, mu_scale=mu_scale)
        util = np.abs(clean) / f_peak
        sigma = cfg.noise_force_frac * fz_n
    else:
        force = lambda s: tire.pure_fy(s, fz_n, mu_scale=mu_scale)  # noqa: E731
        s_peak, f_peak = _peak_slip(force, 0.5)
        slip = np.linspace(0.0, cfg.sweep_beyond_peak * s_peak, cfg.n_points)
        fyc = tire.pure_fy(slip, fz_n, mu_scale=mu_scale)
        util = np.abs(fyc) / f_peak
        if signal == "fy":
            clean, sigma = fyc, cfg.noise_force_frac * fz_n
        else:
            clean, sigma = tire.pure_mz(slip, fz_n, mu_scale=mu_scale), cfg.noise_mz_nm
    measured = clean + rng.normal(0.0, sigma, clean.shape)
    aux = None
    if signal == "mz":  # the lateral force is measured beside the moment
        aux = fyc + rng.normal(0.0, cfg.noise_force_frac * fz_n, fyc.shape)
    return SweepData(signal, slip, measured, clean, util, fz_n, f_peak / fz_n, aux)


def score_utilization(
    mu_hat: np.ndarray, valid: np.ndarray, mu_true: float, utilization: np.ndarray, band: float
) -> float | None:
    """Utilisation [-] at which ``mu_hat`` enters and stays within ``band``.

    Returns the running maximum of ``utilization`` up to the first point from
    which every later estimate is valid and inside the band, or None.
    """
    ok = valid & (np.abs(mu_hat / mu_true - 1.0) <= band)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    return float(np.max(utilization[: k + 1]))


@dataclass
class MethodResult:
    method: str
    signal: str
    level: str  # "high" or "low"
    mu_true: float
    utilization: list[float | None]  # per seed, [-]
    final_mu: list[float]
    trace_mu: list[float] = field(repr=False)  # seed 0 estimate per point
    trace_util: list[float] = field(repr=False)


def _stream(est_factory, data: SweepData, a: float | None) -> tuple[np.ndarray, np.ndarray]:
    est = est_factory()
    mu = np.empty(data.slip.size)
    valid = np.zeros(data.slip.size, dtype=bool)
    if isinstance(est, MFEstimator):
        joint = est.mode == "fy+mz"
        aux = data.aux_fy
        for i, (s, y) in enumerate(zip(data.slip.tolist(), data.measured.tolist())):
            e = est.update(s, y, data.fz_n, float(aux[i]) if joint and aux is not None else None)
            mu[i], valid[i] = e.mu, e.valid
        return mu, valid
    for i, (s, y) in enumerate(zip(data.slip.tolist(), data.measured.tolist())):
        e = est.update(s, y, data.fz_n, a)
        mu[i], valid[i] = e.mu, e.valid
    return mu, valid


_Factory = Callable[[], RealtimeEstimator | MFEstimator]


def _methods(mf: MagicFormula, fz: float, cfg: Table3Config
             ) -> list[tuple[str, str, _Factory, float | None, MagicFormula | None]]:
    """(name, signal, factory, a, data_tire) of every method in the table.

    ``mf`` is the estimators' (model) tire; ``data_tire`` None means the run's data tire.
    """
    a_geom = mf.contact_half_length(fz)
    t0 = float(mf.pneumatic_trail(1e-4, fz))
    a_trail = 3.0 * t0  # brush-equivalent half length: t(0) = a/3
    w = cfg.window
    out: list[tuple[str, str, _Factory, float | None, MagicFormula | None]] = [
        ("fx paper", "fx", lambda: RealtimeEstimator.paper("fx", window=w), None, None),
        ("fx tirenet", "fx", lambda: RealtimeEstimator("fx", window=w), None, None),
        ("fx tirenet, origin line", "fx",
         lambda: RealtimeEstimator("fx", window=w, line_intercept=False), None, None),
        ("fy paper", "fy", lambda: RealtimeEstimator.paper("fy", window=w), None, None),
        ("fy tirenet", "fy", lambda: RealtimeEstimator("fy", window=w), None, None),
        ("fy tirenet, origin line", "fy",
         lambda: RealtimeEstimator("fy", window=w, line_intercept=False), None, None),
    ]
    if a_geom is not None:
        a_g = float(a_geom)
        out.append(("mz paper (a from .tir)", "mz",
                    lambda: RealtimeEstimator.paper("mz", window=w), a_g, None))
        out.append(("mz brush (a from .tir)", "mz",
                    lambda: RealtimeEstimator("mz", window=w), a_g, None))
    out.append(("mz brush (a = 3 t0)", "mz", lambda: RealtimeEstimator("mz", window=w), a_trail, None))
    sm, sf = cfg.noise_mz_nm, cfg.noise_force_frac * fz

    def mfe(mode: str) -> _Factory:
        return lambda: MFEstimator(mode, mf, window=w, sigma_force=sf, sigma_mz=sm)

    if cfg.exact_model:
        mismatch = mf.with_scaling(LKY=cfg.mismatch_lky, LTR=cfg.mismatch_ltr)
        mis = f"LKY {cfg.mismatch_lky:g}, LTR {cfg.mismatch_ltr:g} tire"
        out.append(("mz MF-scale LMUY+LKY (same tire)", "mz", mfe("mz"), None, None))
        out.append((f"mz MF-scale LMUY+LKY ({mis})", "mz", mfe("mz"), None, mismatch))
        out.append((f"fy+mz MF-scale LMUY+LKY+LTR ({mis})", "mz", mfe("fy+mz"), None, mismatch))
        out.append(("fx MF-scale LMUX+LKX+shift (same tire)", "fx", mfe("fx"), None, None))
        out.append(("fy MF-scale LMUY+LKY+shift (same tire)", "fy", mfe("fy"), None, None))
    else:
        out.append(("fx MF-scale LMUX+LKX+shift", "fx", mfe("fx"), None, None))
        out.append(("fy MF-scale LMUY+LKY+shift", "fy", mfe("fy"), None, None))
        out.append(("mz MF-scale LMUY+LKY", "mz", mfe("mz"), None, None))
        out.append(("fy+mz MF-scale LMUY+LKY+LTR", "mz", mfe("fy+mz"), None, None))
    return out


def _tires(cfg: Table3Config) -> tuple[MagicFormula, MagicFormula, dict]:
    """The data (plant) tire, the estimators' (model) tire and a description of both."""
    if cfg.plant_seed is not None:
        from tirenet.vehicle.plants import NOMINAL_TIRE, plant_for_seed

        plant = plant_for_seed(cfg.plant_seed)
        data = plant.tire_model()
        model_path = cfg.model_tir_path or NOMINAL_TIRE
        desc = {"plant": plant.label, "plant_tire": plant.describe()["tire"]}
    else:
        data = MagicFormula.from_tir(cfg.tir_path)
        model_path = cfg.model_tir_path or cfg.tir_path
        desc = {"plant": str(cfg.tir_path)}
    model = data if cfg.exact_model else MagicFormula.from_tir(model_path)
    desc["model"] = str(model_path)
    return data, model, desc


def run_table3(cfg: Table3Config, progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Run the benchmark; returns a JSON-ready dict (see ``tirenet bench table3``)."""
    data_mf, mf, desc = _tires(cfg)
    fz = float(cfg.fz_n or data_mf.fnomin_n)
    levels = {
        "high": get_surface(cfg.high_surface).mf_mu_scale,
        "low": get_surface(cfg.low_surface).mf_mu_scale,
    }
    jobs = [(m, lvl) for m in _methods(mf, fz, cfg) for lvl in levels]
    plant_mf = data_mf
    it = progress(jobs) if progress else jobs
    results: list[MethodResult] = []
    for (name, signal, factory, a, data_tire), lvl in it:
        utils, finals = [], []
        trace_mu: list[float] = []
        trace_u: list[float] = []
        mu_true = math.nan
        for seed in cfg.seeds:
            rng = np.random.default_rng([seed, _SIGNAL_ID[signal], int(lvl == "low")])
            d = make_sweep(plant_mf, signal, levels[lvl], fz, rng, cfg, data_tire=data_tire)
            mu_hat, valid = _stream(factory, d, a)
            utils.append(score_utilization(mu_hat, valid, d.mu_true, d.utilization, cfg.band))
            finals.append(float(mu_hat[-1]))
            mu_true = d.mu_true
            if not trace_mu:
                trace_mu, trace_u = mu_hat.tolist(), d.utilization.tolist()
        results.append(MethodResult(name, signal, lvl, mu_true, utils, finals, trace_mu, trace_u))
    return {
        "config": asdict(cfg),
        "tire": {"path": str(cfg.tir_path), "version": data_mf.version, "fz_n": fz,
                 "model_version": mf.version, **desc},
        "levels": levels,
        "paper": PAPER_TABLE3,
        "results": [asdict(r) for r in results],
    }


def summarize(result: dict) -> list[dict]:
    """One row per method: median and worst utilisation [%] at high and low mu."""
    rows: dict[str, dict] = {}
    for r in result["results"]:
        row = rows.setdefault(r["method"], {"method": r["method"], "signal": r["signal"]})
        u = [np.inf if v is None else v for v in r["utilization"]]
        med, worst = float(np.median(u)), float(np.max(u))
        row[r["level"]] = {
            "median_pct": None if not math.isfinite(med) else 100 * med,
            "worst_pct": None if not math.isfinite(worst) else 100 * worst,
            "mu_true": r["mu_true"],
        }
        paper = result["paper"][r["signal"]][0 if r["level"] == "high" else 1]
        row[r["level"]]["paper_pct"] = paper
        row[r["level"]]["meets_paper"] = math.isfinite(worst) and 100 * worst <= paper
    return list(rows.values())


def format_table(result: dict) -> str:
    """Markdown table of :func:`summarize` beside the paper's figures."""

    def cell(d: dict) -> str:
        if d["worst_pct"] is None:
            med = "never" if d["median_pct"] is None else f"{d['median_pct']:.0f}"
            return f"{med} (worst: never)"
        return f"{d['median_pct']:.0f} (worst {d['worst_pct']:.0f})"

    lines = [
        "| method | high mu: util. % | paper | low mu: util. % | paper | meets paper |",
        "|---|---|---|---|---|---|",
    ]
    for row in summarize(result):
        h, lo = row["high"], row["low"]
        ok = "yes" if h["meets_paper"] and lo["meets_paper"] else "no"
        lines.append(
            f"| {row['method']} | {cell(h)} | {h['paper_pct']:.0f} | {cell(lo)} | "
            f"{lo['paper_pct']:.0f} | {ok} |"
        )
    return "\n".join(lines)


def save_json(result: dict, path: Path) -> None:
    path.write_text(json.dumps(result, indent=1, default=float))
