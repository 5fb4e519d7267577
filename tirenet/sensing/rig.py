"""Intelligent-tire rig simulator: inner-liner radial and circumferential acceleration.

One call, :func:`simulate_run`, produces a constant-condition run of ``n_rev`` wheel
revolutions of a tri-axial accelerometer glued to the inner liner (Singh & Taheri 2015,
section 7; Niskanen & Tuononen 2015), as a :class:`tirenet.sensing.rigdata.RigRun`
(what a rig records) plus a separate :class:`RigTruth` (what only tests and scoring may
read: true edge positions, contact length, nuisance draws).

Signal model (all SI, accelerations in m/s^2; ``u`` is the position along the contact
patch, -1 at the leading edge, +1 at the trailing edge)
-------------------------------------------------------------------------------------
* Kinematics: wheel speed ``Omega = v (1 + slip_ratio) / Re``, rolling radius
  ``Re = R0 - delta/3`` [Pacejka2005, sec. 9.2.2, radial-ply tire], deflection
  ``delta = Fz / Cz``, vertical stiffness ``Cz = Cz0 (1 + PFZ1 dp)`` with
  ``dp = (p - p0)/p0`` [MF61 tir: PFZ1 = 0.88241].  Contact half-length
  ``a = R0 (Q_RA2 Fz/(Cz R0) + Q_RA1 sqrt(Fz/(Cz R0)))`` [MF61, MFeval; Q_RA1 = 0.60147,
  Q_RA2 = 0.81974 from the MF 6.1 sample tire].  The sensor crosses the patch in
  ``2a/(Omega Re)`` (= ``2a/v`` free rolling).
* Radial: centripetal level ``Omega^2 r_s`` outside the patch (``r_s`` the liner radius,
  ``R0 - 12 mm`` tread+belt, ours), ~0 in the patch (the liner moves straight), with edge
  peaks just outside the patch [NiskanenTuononen2015, Fig. 3].
* Circumferential: opposite-sign peaks at entry (+) and exit (-) [Savaresi2008
  (Pirelli Cyber Tyre); Braghin2006].
* Gravity: +-1 g at the rotation frequency on both axes (the sensor turns with the wheel).
* Texture: road profile with displacement PSD ``S(n) ~ MPD^2 n^-2`` in wavenumber ``n``
  (the ISO 8608 unevenness slope w = 2, extended to macrotexture: ours), seen at
  ``f = v n`` (kinematics) (this sets the spectral shape), differentiated twice, enveloped by the tread (wavelengths
  below ``8 mm`` filtered, ours after Clapp 1984 enveloping) and a tread-to-liner
  transmissibility roll-off at 1.5 kHz (ours); strong in and near the patch, 10 % of it
  elsewhere (belt transmission, ours).  Level ~ MPD (ours) and ~ v^1.75 (tire/road
  noise speed law, 30-40 dB/decade, Sandberg & Ejsmont 2002), 4.5 % of the
  centripetal level at MPD 0.8 mm and 60 km/h (ours).  MPD from the catalogue ([ISO13473]).
* Loose surfaces (``loose``, gravel): Poisson impacts of stones in the patch, 400 per
  metre travelled (ours), each a 0.2 ms broadband pulse.
* Belt modes 90/140/260 Hz and cavity mode ``c/(2 pi r_m)`` (~200 Hz) [Kindt2009:
  belt modes 80-300 Hz; Sakata1990: cavity], damping ratio 0.04
  (belt) and 0.02 (cavity) (ours), driven by the edge impacts and the texture force.
* Tread pitch: tone at ``Omega Re / pitch`` (pitch ~30 mm, ours: a typical passenger-tire value) with a random
  sequence of three pitch lengths 0.85/1.00/1.15 (pitch sequencing, Varterasian 1969;
  ratios ours), excited in the patch.
* Water film (``water_film_mm > 0``): hydrodynamic pressure ~ rho v^2 / 2 at the leading
  edge (water wedge) and squeeze-film flow in the pre-trailing region (Hanatsuka et al.
  2013, CAIS; Niskanen & Tuononen 2015): band noise 800-5000 Hz whose level relative to
  the centripetal level grows with sqrt(film depth) (ours).
* Stick-slip: brush-model sliding fraction of the patch ``f_sl = min(1, theta s)`` with
  ``theta = C/(3 mu Fz)`` and ``s`` the combined theoretical slip ([SinghTaheri2015],
  eq. 4), in the rear of the patch; broadband 1-4 kHz noise of relative amplitude
  ``K_SS f_sl mu / mu_dry`` (ours: band and place, 1-4 kHz in the rear of the patch
  where sliding starts, are assumptions of this simulator, not fitted to a measurement).
  The factor ``mu / mu_dry`` (``mu_dry`` the catalogue's dry asphalt): the
  vibration is excited by the release of the tread's shear stress, which in the sliding
  zone of the brush model is ``mu q(x)`` (Pacejka 2005, sec. 3.2; [SinghTaheri2015], eqs. 1-4),
  so a tread sliding on ice (mu ~0.1) is excited about ten times less than on dry
  asphalt; without it the low-friction surfaces (packed snow, ice), fully sliding at
  1-3 % slip, would carry a dry-asphalt-sized stick-slip signature.
* Snow compaction (surfaces with a snow cover, ``Surface.snow_density_mg_m3``: packed
  snow).  The loaded tire compacts the cover from its density ``rho_0`` to the final
  density ``rho_f`` of CRREL Report 95-7 (eq. 1 and its table: ``rho_f`` = 0.50 Mg/m^3 for
  a maximum contact pressure <= 210 kPa, 0.55 above 210, 0.60 above 350, 0.65 above 700
  kPa), so the patch sinks ``z = h (1 - rho_0/rho_f)`` (0 where ``rho_0 >= rho_f``) into
  a cover of thickness ``h``.  The maximum contact pressure is taken as the inflation
  pressure (ours: a radial tire's contact pressure is of the order of its inflation
  pressure).  Per run ``rho_0 ~ U`` over the catalogue's compacted-snow range 0.45-0.75
  Mg/m^3 (Wikipedia "Snow tire") and ``h ~ U(10, 50) mm`` (ours), so most runs (snow
  denser than ``rho_f``) do not sink at all and the others sink 0-9 mm.  The CRREL
  relation was fitted on shallow fresh snow (0.11-0.25 Mg/m^3, 10-37 cm deep): using it
  for compacted snow is an extrapolation (ours).  Geometry (ours, after the flexible
  tyre on soft ground: a flat part plus a curved entry part): the tread ahead of the flat
  patch follows the periphery, ``(x^2 - a^2) / (2 R0)`` above the patch plane, and meets
  the snow surface at ``x_f = sqrt(a^2 + 2 R0 z)``; the compacted snow does not spring
  back, so the rear half stays ``a``.  The contact begins at ``-x_f`` (true leading edge,
  contact length ``a + x_f``).  In the entry arc the compaction pressure builds up from 0
  at the snow surface, so the radial drop ramps linearly from 0 at ``-x_f`` to full at
  ``-a`` (ours), the leading radial edge peak sits ahead of ``-x_f``, and the
  circumferential entry peak spreads over the arc with its area kept (the area is the
  liner's change of tangential velocity, set by the geometry, not by how fast it is
  reached; width ``sqrt(w^2 + L^2/12)``, a Gaussian convolved with the arc, ours).
  Without sinkage (asphalt, ice, dense snow) nothing changes.
* Sensor: white noise density 5 mg/sqrt(Hz) (``RunConditions.noise_density_mg`` sets
  another per run; ours, order of +-500 g MEMS/piezoresistive
  parts), zero-phase anti-alias low-pass (8th-order Butterworth magnitude at 0.39 fs,
  like a DAQ's linear-phase digital filter with its delay compensated; ours).
* Nuisance per run (``nuisance=True``): sensor gain per axis N(1, 0.05) (datasheet
  sensitivity tolerance +-5 %, ours), mounting misalignment N(0, 2 deg) mixing the axes,
  temperature U(0, 50) C shifting modal frequencies by -0.2 %/C from 25 C and the tread
  transmissibility (ours), surface realisation (MPD x lognormal(0.2), film depth x
  lognormal(0.3), friction N(mu_peak, mu_std) of the catalogue), tire realisation (edge
  peak heights, circumferential peak height, pitch sequence, belt frequencies +-5 %).

Every random draw goes through the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import cast

import numpy as np

from tirenet.constants import G_MPS2, G_UNIT_MPS2
from tirenet.tire.surfaces import Surface, get_surface
from tirenet.errors import InputError

__all__ = ["TireSpec", "RunConditions", "RigTruth", "simulate_run", "TIRES",
           "DEFAULT_FS_HZ", "snow_final_density", "snow_sinkage_m",
           "snow_entry_half_length", "texture_rms_level"]

DEFAULT_FS_HZ = 25600.0  # a common DAQ rate (>= 20 kHz asked for)
SPEED_OF_SOUND = 343.0  # air at 20 C [m/s]

# ---- constants of the signal model (see the module docstring for sources) ------------
LINER_OFFSET_M = 0.012       # tread + belt thickness between road and liner (ours)
EDGE_WIDTH = 0.035           # edge transition width in u units (ours)
EDGE_PEAK_OFFSET = 0.10      # radial edge peak distance outside the patch, u units (ours)
EDGE_PEAK_WIDTH = 0.09       # (ours)
CIRC_PEAK_WIDTH = 0.12       # circumferential peak width in u units (ours)
TEXTURE_GAIN = 0.045         # texture rms / centripetal at MPD 0.8 mm, 60 km/h (ours)
TEXTURE_SPEED_EXP = 1.75     # level ~ v^1.75: tire/road noise speed law 35 dB/decade
                             # (Sandberg & Ejsmont 2002, B = 30-40 dB/decade)
TEXTURE_ENVELOPE_M = 0.008   # tread enveloping wavelength (ours, after Clapp 1984)
TREAD_ROLLOFF_HZ = 1500.0    # tread-to-liner transmissibility corner (ours)
OFF_PATCH_TRANSMISSION = 0.1  # texture seen away from the patch (ours)
STONE_RATE_PER_M = 400.0     # loose-stone impacts per metre (ours)
STONE_GAIN = 0.6             # stone impact peak / centripetal (ours)
MODAL_GAIN = 0.03            # modal response scale / centripetal (ours)
PITCH_GAIN = 0.015           # tread-pitch tone / centripetal (ours)
WATER_GAIN = 0.06            # water noise rms / centripetal at 1 mm film (ours)
K_SS = 0.18                  # stick-slip rms / centripetal at full sliding, dry-asphalt mu (ours)
NOISE_DENSITY = 5e-3 * G_UNIT_MPS2  # sensor noise [m/s^2/sqrt(Hz)]: 5 mg/sqrt(Hz) (ours)
AA_CORNER = 0.39             # anti-alias corner as a fraction of fs (ours)
AA_ORDER = 8
# final density of snow compacted under a tire [Mg/m^3] by maximum contact pressure [Pa]
# (CRREL Report 95-7, table after eq. 1): rho_f for p_max above each threshold
SNOW_FINAL_DENSITY = ((700e3, 0.65), (350e3, 0.60), (210e3, 0.55), (0.0, 0.50))


def snow_final_density(p_max_pa: float) -> float:
    """Final density [Mg/m^3] of snow compacted under contact pressure ``p_max_pa``
    (CRREL Report 95-7: 0.50 up to 210 kPa, 0.55 above, 0.60 above 350, 0.65 above 700)."""
    for p_thr, rho_f in SNOW_FINAL_DENSITY:
        if p_max_pa > p_thr:
            return rho_f
    return SNOW_FINAL_DENSITY[-1][1]


def snow_sinkage_m(layer_m: float, density_mg_m3: float, p_max_pa: float) -> float:
    """Sinkage [m] of a tire into a snow cover (CRREL Report 95-7, eq. 1):
    ``z = h (1 - rho_0 / rho_f)``, 0 where the cover is already denser than ``rho_f``."""
    rho_f = snow_final_density(p_max_pa)
    return float(max(0.0, layer_m * (1.0 - density_mg_m3 / rho_f)))


def snow_entry_half_length(a_m: float, radius_m: float, sinkage_m: float) -> float:
    """Distance [m] from the patch centre to where the tread meets the snow surface, the
    periphery ahead of the flat patch being ``(x^2 - a^2)/(2 R0)`` above the patch plane
    (geometry ours, see the module docstring): ``sqrt(a^2 + 2 R0 z)``."""
    return float(np.sqrt(a_m ** 2 + 2.0 * radius_m * max(0.0, sinkage_m)))


@dataclass(frozen=True)
class TireSpec:
    """Tire properties the simulator needs (defaults: a 205/55R16 passenger tire).

    ``radius_m`` from the size designation; ``cz0_npm`` (vertical stiffness at nominal
    pressure) ours, typical of passenger tires (the MF 6.1 sample 255-wide tire has
    315 kN/m); ``pfz1``, ``q_ra1``, ``q_ra2`` from the MF 6.1 sample ``.tir`` file;
    ``cx_n`` = the paper's C_init 110 kN; ``cy_npr`` = 52 kN/rad (ours, inside the 52-53 kN/rad
    that brush fits to a real test vehicle are reported to give; the source could not be
    confirmed); ``pitch_m`` 30 mm (ours, typical); belt modes ours inside 80-300 Hz [Kindt2009]
    (at ``nominal_pressure_pa``); ``mode_pressure_share`` None keeps them fixed, a share
    in [0, 1] lets them follow the run's pressure (the size family,
    :mod:`tirenet.sensing.tire_family`).
    """

    tire_id: str = "205/55R16"
    radius_m: float = 0.316
    width_m: float = 0.205
    section_height_m: float = 0.113
    cz0_npm: float = 220e3
    nominal_pressure_pa: float = 2.3e5
    pfz1: float = 0.88241
    q_ra1: float = 0.60147
    q_ra2: float = 0.81974
    cx_n: float = 110e3
    cy_npr: float = 52e3
    pitch_m: float = 0.030
    belt_modes_hz: tuple[float, ...] = (90.0, 140.0, 260.0)
    mode_pressure_share: float | None = None

    def belt_modes_at(self, pressure_pa: float) -> tuple[float, ...]:
        """Belt-mode frequencies [Hz] at inflation pressure ``pressure_pa`` [Pa].

        ``belt_modes_hz`` unchanged when ``mode_pressure_share`` is None (the shipped
        tires: modes fixed); otherwise the share ``s`` of each squared frequency that
        the ring model puts on the inflation terms scales with the pressure:
        ``f = f_nom sqrt(s p / p_nom + 1 - s)`` (:mod:`tirenet.sensing.tire_family`).
        """
        if self.mode_pressure_share is None:
            return self.belt_modes_hz
        s = self.mode_pressure_share
        k = float(np.sqrt(s * float(pressure_pa) / self.nominal_pressure_pa + 1.0 - s))
        return tuple(f * k for f in self.belt_modes_hz)

    def vertical_stiffness(self, pressure_pa):
        dp = (np.asarray(pressure_pa) - self.nominal_pressure_pa) / self.nominal_pressure_pa
        return self.cz0_npm * (1.0 + self.pfz1 * dp)

    def contact_half_length(self, fz_n, pressure_pa):
        """MF 6.1 contact half-length [m] (MFeval form, see module docstring)."""
        q = np.asarray(fz_n) / (self.vertical_stiffness(pressure_pa) * self.radius_m)
        return self.radius_m * (self.q_ra2 * q + self.q_ra1 * np.sqrt(q))

    def cavity_hz(self) -> float:
        """Air-cavity resonance c / (2 pi r_mid) (Sakata et al. 1990)."""
        return SPEED_OF_SOUND / (2 * np.pi * (self.radius_m - self.section_height_m / 2))


TIRES = {
    "205/55R16": TireSpec(),
    # second size for held-out tests: an SUV tire (radius from the designation, stiffness ours)
    "255/55R19": TireSpec(tire_id="255/55R19", radius_m=0.382, width_m=0.255,
                          section_height_m=0.140, cz0_npm=290e3, nominal_pressure_pa=2.5e5,
                          cx_n=150e3, cy_npr=70e3, pitch_m=0.033,
                          belt_modes_hz=(75.0, 120.0, 230.0)),
}


@dataclass(frozen=True)
class RunConditions:
    """Operating conditions of one run (constant during the run)."""

    surface: str
    speed_mps: float
    fz_n: float = 4000.0
    pressure_pa: float = 2.3e5
    slip_ratio: float = 0.0
    slip_angle_rad: float = 0.0
    tire: TireSpec = field(default_factory=TireSpec)
    noise_density_mg: float | None = None
    """Sensor white-noise density [mg/sqrt(Hz)] of this run; None: the rig's
    :data:`NOISE_DENSITY` (5 mg/sqrt(Hz))."""

    def __post_init__(self) -> None:
        get_surface(self.surface)
        if self.noise_density_mg is not None and not (0.0 <= self.noise_density_mg <= 200.0):
            raise InputError(f"noise_density_mg {self.noise_density_mg} outside 0..200 mg/sqrt(Hz)")
        if not (1.0 <= self.speed_mps <= 60.0):
            raise InputError(f"speed_mps {self.speed_mps} outside 1..60 m/s")
        if not (200.0 <= self.fz_n <= 20000.0):
            raise InputError(f"fz_n {self.fz_n} outside 200..20000 N")
        if not (0.8e5 <= self.pressure_pa <= 5e5):
            raise InputError(f"pressure_pa {self.pressure_pa} outside 0.8e5..5e5 Pa")
        if not (-0.9 < self.slip_ratio < 1.0):
            raise InputError(f"slip_ratio {self.slip_ratio} outside (-0.9, 1)")
        if abs(self.slip_angle_rad) > 0.35:
            raise InputError(f"|slip_angle_rad| {self.slip_angle_rad} > 0.35 rad")


@dataclass(frozen=True)
class RigTruth:
    """What the simulator knows and a rig does not: for tests and scoring only."""

    leading_idx: np.ndarray      # true leading-edge sample positions (float) per revolution
    trailing_idx: np.ndarray     # true trailing-edge sample positions (float)
    contact_length_m: float
    contact_time_s: float
    rev_period_s: float
    centripetal_mps2: float
    rolling_radius_m: float
    deflection_m: float
    sliding_fraction: float
    mu: float
    nuisance: dict

    def to_dict(self) -> dict:
        d = asdict(self)
        d["leading_idx"] = self.leading_idx.tolist()
        d["trailing_idx"] = self.trailing_idx.tolist()
        return d


# ---------------------------------------------------------------------------------------
def _shaped_noise(rng: np.random.Generator, n: int, fs: float, shape, k: int = 2) -> np.ndarray:
    """``k`` independent Gaussian noises (k, n), amplitude spectrum ``shape(f)``, unit rms."""
    from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

    m = next_fast_len(n, real=True)
    spec = rfft(rng.standard_normal((k, m)), axis=1)
    spec *= shape(rfftfreq(m, 1.0 / fs))
    x = irfft(spec, m, axis=1)[:, :n]
    s = np.sqrt(np.mean(x * x, axis=1, keepdims=True))
    return x / np.where(s > 0, s, 1.0)


def texture_rms_level(mpd_mm: float, temp_c: float, speed_mps: float, liner_radius_m: float) -> float:
    """RMS level [m/s^2] of the texture excitation at the liner (before its envelopes).

    ``TEXTURE_GAIN`` times the centripetal level at 60 km/h at MPD 0.8 mm, proportional to
    the macrotexture depth ``mpd_mm`` [mm], ``~ v^TEXTURE_SPEED_EXP`` with the speed
    [m/s], and 0.4 % lower per degree of tread temperature ``temp_c`` above 25 C (a
    warmer tread transmits less; ours). ``liner_radius_m`` [m] sets the centripetal
    reference. The per-run draws of :func:`simulate_run` (MPD, temperature) enter here;
    ``benchmarks/classifier_ceiling.py`` uses it on the run truth's nuisance draws.
    """
    v_ref = 60 / 3.6
    level = TEXTURE_GAIN * (mpd_mm / 0.8) * (v_ref ** 2 / liner_radius_m) * (speed_mps / v_ref) ** TEXTURE_SPEED_EXP
    return level * (1.0 + 0.004 * (25.0 - temp_c))


def _band(f, lo, hi, order=4):
    """Butterworth-like band magnitude (ours: smooth band shaping)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        hp = 1.0 / np.sqrt(1.0 + (lo / np.maximum(f, 1e-9)) ** (2 * order))
    lp = 1.0 / np.sqrt(1.0 + (f / hi) ** (2 * order))
    return hp * lp


def _box(u, lo, hi, w):
    return 0.5 * (np.tanh((u - lo) / w) - np.tanh((u - hi) / w))


def simulate_run(cond: RunConditions, rng: np.random.Generator, *, n_rev: int = 10,
                 fs_hz: float = DEFAULT_FS_HZ, nuisance: bool = True,
                 run_id: str = "run"):
    """Simulate one run; returns ``(RigRun, RigTruth)``.

    Parameters
    ----------
    cond : RunConditions
    rng : numpy.random.Generator
        The only source of randomness.
    n_rev : int
        Revolutions to simulate (the record starts at a random wheel angle).
    fs_hz : float
        Sample rate (>= 20 kHz recommended; >= 8 kHz required).
    nuisance : bool
        Draw the per-run nuisance variation (tire/surface realisation, gain, mounting,
        temperature). False gives the nominal tire on the nominal surface.
    """
    from tirenet.sensing.rigdata import RigMeta, RigRun

    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator")
    if fs_hz < 8000:
        raise InputError(f"fs_hz {fs_hz} too low: >= 8000 Hz required (20 kHz+ recommended)")
    if n_rev < 1:
        raise InputError("n_rev must be >= 1")
    surf: Surface = get_surface(cond.surface)
    tire = cond.tire
    v = float(cond.speed_mps)
    fs = float(fs_hz)

    # ---- nuisance draws (ours, see module docstring) ---------------------------------
    if nuisance:
        gain_r, gain_c = rng.normal(1.0, 0.05, 2)
        mis = rng.normal(0.0, np.deg2rad(2.0))
        temp_c = rng.uniform(0.0, 50.0)
        mpd = surf.mpd_mm * rng.lognormal(0.0, 0.2)
        film = surf.water_film_mm * rng.lognormal(0.0, 0.3)
        mu = max(0.03, rng.normal(surf.mu_peak, surf.mu_std))
        k_edge_l, k_edge_t = rng.uniform(0.25, 0.45, 2)
        k_circ = rng.uniform(0.55, 0.9)
        belt_scale = rng.uniform(0.95, 1.05, len(tire.belt_modes_hz))
        tex_slope = rng.normal(0.0, 0.15)
        if surf.snow_density_mg_m3 is not None:  # drawn last: other surfaces' streams unchanged
            snow_rho = rng.uniform(*surf.snow_density_mg_m3)
            snow_h_mm = rng.uniform(*cast("tuple[float, float]", surf.snow_layer_mm))
    else:
        gain_r = gain_c = 1.0
        mis, temp_c, mpd, film, mu = 0.0, 25.0, surf.mpd_mm, surf.water_film_mm, surf.mu_peak
        k_edge_l = k_edge_t = 0.35
        k_circ = 0.7
        belt_scale = np.ones(len(tire.belt_modes_hz))
        tex_slope = 0.0
        if surf.snow_density_mg_m3 is not None:  # nominal: the middle of the ranges
            snow_rho = float(np.mean(surf.snow_density_mg_m3))
            snow_h_mm = float(np.mean(cast("tuple[float, float]", surf.snow_layer_mm)))
    f_temp = 1.0 - 0.002 * (temp_c - 25.0)  # modal frequency shift (ours)

    # ---- kinematics -------------------------------------------------------------------
    cz = float(tire.vertical_stiffness(cond.pressure_pa))
    delta = cond.fz_n / cz
    a = float(tire.contact_half_length(cond.fz_n, cond.pressure_pa))
    # snow compaction: sinkage z and the entry point -x_f of the contact (module docstring)
    if surf.snow_density_mg_m3 is not None:
        z_snow = snow_sinkage_m(snow_h_mm * 1e-3, snow_rho, float(cond.pressure_pa))
    else:
        snow_rho = snow_h_mm = z_snow = 0.0
    x_f = snow_entry_half_length(a, tire.radius_m, z_snow)
    re = tire.radius_m - delta / 3.0
    r_s = tire.radius_m - LINER_OFFSET_M
    omega = v * (1.0 + cond.slip_ratio) / re
    t_rev = 2 * np.pi / omega
    a_cent = omega ** 2 * r_s
    theta_c = a / re  # half contact angle of the flat patch
    theta_f = x_f / re  # leading contact angle (= theta_c without snow sinkage)
    u_f = -x_f / a  # snow entry point in patch units (-1 without sinkage)
    t_contact = (theta_c + theta_f) / omega

    phi0 = rng.uniform(0, 2 * np.pi)
    n = int(np.ceil(n_rev * t_rev * fs))
    t = np.arange(n) / fs
    phi = phi0 + omega * t                      # wheel angle, 0 = patch centre
    psi = np.mod(phi + np.pi, 2 * np.pi) - np.pi
    u = psi / theta_c                           # patch coordinate
    # true edge times: psi = -theta_f (leading: the contact begins), +theta_c (trailing)
    k = np.arange(-1, n_rev + 2)
    t_le = (2 * np.pi * k - theta_f - phi0) / omega
    t_le_flat = (2 * np.pi * k - theta_c - phi0) / omega  # entry of the flat patch
    t_te = (2 * np.pi * k + theta_c - phi0) / omega
    keep_le = (t_le >= 0) & (t_le <= t[-1])
    keep_te = (t_te >= 0) & (t_te <= t[-1])

    # ---- deterministic deformation shape ---------------------------------------------
    # everything patch-related is evaluated only where |u| < 2.5 (elsewhere it is 0)
    ip = np.flatnonzero(np.abs(u) < max(2.5, 0.8 - u_f))
    ul = u[ip]

    def local(vals):
        out = np.zeros(n)
        out[ip] = vals
        return out

    patch_l = _box(ul, -1.0, 1.0, EDGE_WIDTH)
    arc = -1.0 - u_f  # snow entry arc length in u units (0 without sinkage)
    if arc > 0:  # compaction pressure builds up through the arc: linear ramp (ours)
        patch_l = patch_l + (ul - u_f) / arc * _box(ul, u_f, -1.0, EDGE_WIDTH)
    shape_r = (-patch_l + k_edge_l * np.exp(-0.5 * ((ul - u_f + EDGE_PEAK_OFFSET) / EDGE_PEAK_WIDTH) ** 2)
               + k_edge_t * np.exp(-0.5 * ((ul - 1 - EDGE_PEAK_OFFSET) / EDGE_PEAK_WIDTH) ** 2))
    w_lead = np.sqrt(CIRC_PEAK_WIDTH ** 2 + arc ** 2 / 12.0)  # area kept (module docstring)
    shape_c = k_circ * (CIRC_PEAK_WIDTH / w_lead * np.exp(-0.5 * ((ul - 0.5 * (u_f - 1.0)) / w_lead) ** 2)
                        - np.exp(-0.5 * ((ul - 1) / CIRC_PEAK_WIDTH) ** 2))
    radial = a_cent * (1.0 + local(shape_r))
    circ = a_cent * local(shape_c)
    # gravity (+-G_MPS2 at the rotation frequency; the physics gravity of every simulator)
    radial += G_MPS2 * np.cos(phi)
    circ += G_MPS2 * np.sin(phi)

    # envelopes (ours): near-patch window, leading / pre-trailing regions, rear sliding zone
    near = local(_box(ul, u_f - 0.15, 1.15, 0.08))
    env_tex = OFF_PATCH_TRANSMISSION + (1 - OFF_PATCH_TRANSMISSION) * near

    # ---- texture ------------------------------------------------------------------------
    lam_env = TEXTURE_ENVELOPE_M
    tread_roll = TREAD_ROLLOFF_HZ * f_temp

    def tex_shape(f):
        # displacement PSD ~ n^-2 (n = f/v) -> acceleration amplitude ~ f * sqrt(v)
        fn = np.maximum(f, 1.0)
        amp = fn * (fn / 1000.0) ** tex_slope
        amp = amp / np.sqrt(1 + (fn * lam_env / v) ** 4)      # tread enveloping
        amp = amp / np.sqrt(1 + (fn / tread_roll) ** 2)        # transmissibility
        return amp * _band(f, 20.0, 0.45 * fs, 2)

    # level: TEXTURE_GAIN at MPD 0.8 mm and 60 km/h, ~ MPD, rms ~ sqrt(v)*f-shape;
    # relative to centripetal it falls with speed (texture power ~ v, centripetal ~ v^2)
    tex_level = texture_rms_level(mpd, temp_c, v, r_s)
    tex, tex_r = _shaped_noise(rng, n, fs, tex_shape) * tex_level
    tex_force = tex * near  # texture force in the patch, drives the modes too
    sig_c = tex * env_tex
    sig_r = 0.7 * tex_r * env_tex  # radial sees 70 % of it (ours)

    # loose stones
    if surf.loose:
        n_st = rng.poisson(STONE_RATE_PER_M * v * t[-1])
        st_t = rng.uniform(0, t[-1], n_st)
        idx = np.clip((st_t * fs).astype(int), 0, n - 1)
        imp = np.zeros(n)
        np.add.at(imp, idx, rng.standard_normal(n_st))
        width = max(1, int(2e-4 * fs))
        kern = np.hanning(2 * width + 1)
        stones = np.convolve(imp, kern, mode="same") * STONE_GAIN * a_cent * near
        sig_c += stones
        sig_r += 0.7 * np.roll(stones, 1)

    # ---- tread pitch ---------------------------------------------------------------------
    circumference = 2 * np.pi * re
    n_pitch = max(8, int(round(circumference / tire.pitch_m)))
    lens = rng.choice([0.85, 1.0, 1.15], n_pitch)
    edges = np.concatenate([[0.0], np.cumsum(lens)]) / lens.sum() * 2 * np.pi
    pitch_phase = np.interp(np.mod(phi, 2 * np.pi), edges, np.arange(n_pitch + 1))
    pitch = PITCH_GAIN * a_cent * local(np.sin(2 * np.pi * pitch_phase[ip])) * near
    sig_c += pitch
    sig_r += 0.5 * pitch

    # ---- belt and cavity modes -------------------------------------------------------------
    modes = [(fm * s * f_temp, 0.04, 1.0) for fm, s in zip(tire.belt_modes_at(cond.pressure_pa), belt_scale)]
    modes.append((tire.cavity_hz(), 0.02, 0.5))
    th = np.arange(int(0.15 * fs)) / fs
    h = np.zeros_like(th)
    for fm, zeta, w in modes:
        wn = 2 * np.pi * fm
        h += w * np.exp(-zeta * wn * th) * np.sin(wn * np.sqrt(1 - zeta ** 2) * th)
    exc = np.zeros(n)
    keep_lf = (t_le_flat >= 0) & (t_le_flat <= t[-1])
    for tt, kk in ((t_le_flat[keep_lf], 1.0), (t_te[keep_te], -0.8)):
        np.add.at(exc, np.clip((tt * fs).astype(int), 0, n - 1), kk * a_cent)
    exc += tex_force * 0.02
    from scipy.signal import fftconvolve
    modal = fftconvolve(exc, h)[:n]
    modal *= MODAL_GAIN * a_cent / max(np.max(np.abs(modal)), 1e-12)
    sig_c += modal
    sig_r += 0.8 * modal

    # ---- water film --------------------------------------------------------------------------
    if film > 0:
        env_w = local(_box(ul, -1.35, -0.85, 0.06) + 0.8 * _box(ul, 0.35, 1.0, 0.06))
        lvl = WATER_GAIN * np.sqrt(film / 1.0) * a_cent
        w_c, w_r = _shaped_noise(rng, n, fs, lambda f: _band(f, 800.0, 5000.0, 3))
        sig_c += lvl * w_c * env_w
        sig_r += 0.6 * lvl * w_r * env_w

    # ---- stick-slip in the rear of the patch --------------------------------------------------
    lam = cond.slip_ratio
    sx = lam / (1 + lam)
    sy = np.tan(cond.slip_angle_rad) / (1 + lam)
    c_eff = tire.cx_n if abs(sx) >= abs(sy) else tire.cy_npr
    s_comb = float(np.hypot(sx, sy))
    f_sl = float(min(1.0, c_eff / (3 * mu * cond.fz_n) * s_comb))
    if f_sl > 0:
        env_ss = local(_box(ul, 1.0 - 2.0 * f_sl, 1.0, 0.05))
        ss_c, ss_r = _shaped_noise(rng, n, fs, lambda f: _band(f, 1000.0, 4000.0, 3))
        lvl = K_SS * f_sl * (mu / get_surface("dry_asphalt").mu_peak) * a_cent
        sig_c += lvl * ss_c * env_ss
        sig_r += 0.5 * lvl * ss_r * env_ss

    radial = radial + sig_r
    circ = circ + sig_c

    # ---- sensor: mounting, gain, noise, anti-alias -------------------------------------------
    cm, sm = np.cos(mis), np.sin(mis)
    r_m = gain_r * (cm * radial + sm * circ)
    c_m = gain_c * (cm * circ - sm * radial)
    density = NOISE_DENSITY if cond.noise_density_mg is None else cond.noise_density_mg * 1e-3 * G_UNIT_MPS2
    noise_rms = density * np.sqrt(fs / 2)
    r_m = r_m + noise_rms * rng.standard_normal(n)
    c_m = c_m + noise_rms * rng.standard_normal(n)
    from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

    m = next_fast_len(n + int(0.01 * fs), real=True)  # padded: no wrap-around ringing
    f = rfftfreq(m, 1.0 / fs)
    aa = 1.0 / np.sqrt(1.0 + (f / (AA_CORNER * fs)) ** (2 * AA_ORDER))
    both = rfft(np.stack([r_m, c_m]), m, axis=1) * aa
    r_m, c_m = irfft(both, m, axis=1)[:, :n]

    meta = RigMeta(surface=surf.name, speed_mps=v, fz_n=float(cond.fz_n),
                   pressure_pa=float(cond.pressure_pa), slip_ratio=float(cond.slip_ratio),
                   slip_angle_rad=float(cond.slip_angle_rad), tire_id=tire.tire_id,
                   tire_radius_m=tire.radius_m, source="tirenet.sensing.rig")
    run = RigRun(run_id=run_id, radial=r_m.astype(np.float32),
                 circumferential=c_m.astype(np.float32), fs_hz=fs, meta=meta)
    truth = RigTruth(
        leading_idx=t_le[keep_le] * fs, trailing_idx=t_te[keep_te] * fs,
        contact_length_m=a + x_f, contact_time_s=float(t_contact), rev_period_s=float(t_rev),
        centripetal_mps2=float(a_cent), rolling_radius_m=float(re), deflection_m=float(delta),
        sliding_fraction=f_sl, mu=float(mu),
        nuisance=dict(gain_r=float(gain_r), gain_c=float(gain_c),
                      misalignment_rad=float(mis), temperature_c=float(temp_c),
                      mpd_mm=float(mpd), water_film_mm=float(film), k_circ=float(k_circ),
                      k_edge=(float(k_edge_l), float(k_edge_t)), texture_slope=float(tex_slope),
                      snow_density_mg_m3=float(snow_rho), snow_layer_mm=float(snow_h_mm),
                      snow_sinkage_m=float(z_snow)),
    )
    return run, truth
