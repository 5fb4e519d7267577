"""Independent numeric cross-check of :mod:`tirenet.tire.magic_formula` against MFeval.

The reference below is a deliberately plain, scalar (Python ``float``) transcription
of MFeval's steady-state solver, written from its MATLAB source
``+mfeval/Solver.m`` (M. Furlan, BSD-3; read as vendored in the public repository
``LHRIC/Vogel_SIM`` at commit 183525fb346741406a62727c98c9a802f748dae9, functions
``calculateBasic``, ``calculateFx0``, ``calculateFy0``, ``calculateMz0``,
``calculateFx``, ``calculateFy``, ``calculateMz`` and ``doForcesAndMoments``), and
checked against the Julia port ``matheusft/MFeval_julia`` (``src/solver/*.jl``).
It was written without looking at ``tirenet/tire/magic_formula.py``.

MFeval settings reproduced (``useMode = 111``):

* limits check on (the grid stays inside every range of the sample files, so the
  only effects are the ``Ey``/``Et``/``Eyk`` <= 1 clips and ``Fz_lowLimit`` in Mz0);
* ``useAlphaStar`` false: ``alpha_star = alpha``, ``gamma_star = gamma``;
* no turn slip: all zeta = 1;
* ``Amu = 1`` (``LMUX_prime = LMUX_star``), ``LMUV = 0``;
* ``Vsx = -kappa*|Vcx|``, ``Vsy = tan(alpha)*|Vcx|``, ``Vc = hypot(Vcx, Vsy)``,
  ``alpha_prime = acos(Vcx / (Vc + 1e-6))`` (4.E6, 4.E6a);
* MATLAB ``sign`` semantics (``sign(0) = 0``) except where Solver.m forces 1.

No published MFeval output table for ``MagicFormula61_Parameters.tir`` was found
(MFeval.jl's ``test/reference_data`` holds only a ``.gitkeep``; its MATLAB
generator script is not accompanied by data), so this transcription is the reference.

Conventions: MFeval works in the file's ISO-W frame; kappa > 0 driving gives Fx > 0,
and with the sample file's negative PKY1 a positive alpha gives Fy < 0 and (through
``Mz = -t*Fy + ...``) Mz > 0 at small alpha, which is also tirenet's convention.
MFeval ignores ``TYRESIDE``; the MF 6.1 sample file is ``TYRESIDE = 'RIGHT'``, so
tirenet's default (un-mirrored) model must reproduce MFeval exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tir import SAMPLE_TIR_52, SAMPLE_TIR_61, read_tir

EPS = 1e-6  # MFeval's epsilon{x,y,k,v}

# Defaults MFeval's readTIR uses for parameters absent from a file (the MF 5.2
# sample lacks these); taken from MFeval.jl's TireParams, which mirrors readTIR.m.
_DEFAULTS = {
    "PKY4": 2.0, "PKY5": 0.0, "PKY6": -1.0, "PKY7": 0.0, "PEY5": 0.0,
    "PPX1": 0.0, "PPX2": 0.0, "PPX3": 0.0, "PPX4": 0.0,
    "PPY1": 0.0, "PPY2": 0.0, "PPY3": 0.0, "PPY4": 0.0, "PPY5": 0.0,
    "PPZ1": 0.0, "PPZ2": 0.0, "QDZ10": 0.0, "QDZ11": 0.0, "PHY3": 0.0,
    "RBX3": 0.0, "RBY4": 0.0, "LKYC": 1.0, "LKZC": 1.0, "NOMPRES": 220000.0,
    "FZMIN": 100.0,
}


def _sign(x: float) -> float:
    """MATLAB ``sign``: 0 at 0."""
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _sign1(x: float) -> float:
    """``sign`` with ``sign(0)`` replaced by 1 (as Solver.m does for Dx, Dy, Kya, Vc)."""
    return -1.0 if x < 0 else 1.0


class MFevalRef:
    """Scalar transcription of MFeval Solver.m (steady state, useMode 111)."""

    def __init__(self, path, *, exa_cap: bool = False, mz52: str = "4.0.0") -> None:
        # exa_cap: the current Solver.m has the 4.E56 ``Exa <= 1`` clip commented out
        # (False); an older MFeval release applied it under useLimitsCheck (True).
        # mz52: MF 5.2 combined Mz. "4.0.0": MFeval 4.0.0's calculateMz (read in
        # mathworks/Simscape-Vehicle-Templates, Libraries/Vehicle/Tire/MFEval/MFeval_4p0/
        # MFeval/+mfeval/Solver.m, commit 0a17f155) takes SVyk from calculateFy called with
        # the gamma = 0 Fy0/muy (and the actual gamma_star); "legacy": the Vogel_SIM copy
        # uses the SVyk of the combined Fy.
        self.exa_cap = exa_cap
        self.mz52 = mz52
        c = dict(_DEFAULTS)
        c.update({k: v for k, v in read_tir(path).coefficients().items() if v is not None})
        self.c = c
        self.mf52 = int(c["FITTYP"]) in (6, 21)
        if "INFLPRES" not in c:
            c["INFLPRES"] = c["NOMPRES"]

    # ---------------------------------------------------------------- basic
    def _basic(self, kappa, alpha, fz, gamma, p, vcx):
        c = self.c
        vsy = math.tan(alpha) * abs(vcx)
        vc = math.hypot(vcx, vsy)
        fz0p = c["LFZO"] * c["FNOMIN"]  # 4.E1
        b = {
            "kappa": kappa, "alpha": alpha, "gamma": gamma, "Fz": fz, "Vcx": vcx,
            "Fz0p": fz0p,
            "dfz": (fz - fz0p) / fz0p,  # 4.E2a
            "dpi": (p - c["NOMPRES"]) / c["NOMPRES"],  # 4.E2b
            "alpha_star": alpha, "gamma_star": gamma,  # useAlphaStar = false
            "alpha_prime": math.acos(vcx / (vc + EPS * _sign1(vc))),  # 4.E6, 4.E6a
            # LMUV = 0 -> LMU*_star = LMU*; Amu = 1 -> LMU*_prime = LMU*_star (4.E7, 4.E8)
            "LMUX_star": c["LMUX"], "LMUX_prime": c["LMUX"],
            "LMUY_star": c["LMUY"], "LMUY_prime": c["LMUY"],
        }
        return b

    # ---------------------------------------------------------------- Fx0
    def _fx0(self, b):
        c = self.c
        fz, dfz, dpi, g = b["Fz"], b["dfz"], b["dpi"], b["gamma"]
        cx = c["PCX1"] * c["LCX"]  # 4.E11
        mux = ((c["PDX1"] + c["PDX2"] * dfz) * (1 + c["PPX3"] * dpi + c["PPX4"] * dpi**2)
               * (1 - c["PDX3"] * g**2) * b["LMUX_star"])  # 4.E13
        if fz == 0:
            mux = 0.0
        dx = mux * fz  # 4.E12 (zeta1 = 1)
        kxk = (fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz)
               * (1 + c["PPX1"] * dpi + c["PPX2"] * dpi**2) * c["LKX"])  # 4.E15
        bx = kxk / (cx * dx + EPS * _sign1(dx))  # 4.E16
        shx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]  # 4.E17
        svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * b["LMUX_prime"]  # 4.E18
        kx = b["kappa"] + shx  # 4.E10
        # 4.E14; Solver.m has the Ex <= 1 clip commented out
        ex = (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2) * (1 - c["PEX4"] * _sign(kx)) * c["LEX"]
        fx0 = dx * math.sin(cx * math.atan(bx * kx - ex * (bx * kx - math.atan(bx * kx)))) + svx  # 4.E9
        if b["Vcx"] < 0:
            fx0 = -fx0
        return fx0, mux, kxk

    # ---------------------------------------------------------------- Fy0
    def _fy0(self, b, gamma_star):
        """calculateFy0 with the given gamma_star (MFeval passes 0 for the sub-0 calls)."""
        c = self.c
        fz, dfz, dpi, fz0p = b["Fz"], b["dfz"], b["dpi"], b["Fz0p"]
        gs = gamma_star
        kya = (c["PKY1"] * fz0p * (1 + c["PPY1"] * dpi) * (1 - c["PKY3"] * abs(gs))
               * math.sin(c["PKY4"]
                          * math.atan((fz / fz0p) / ((c["PKY2"] + c["PKY5"] * gs**2) * (1 + c["PPY2"] * dpi))))
               * c["LKY"])  # 4.E25 (zeta3 = 1)
        svyg = fz * (c["PVY3"] + c["PVY4"] * dfz) * gs * c["LKYC"] * b["LMUY_prime"]  # 4.E28
        if self.mf52:
            kya0 = c["PKY1"] * fz0p * math.sin(c["PKY4"] * math.atan(fz / (c["PKY2"] * fz0p))) * c["LKYC"]
            kyg0 = (c["PHY3"] * kya0 + fz * (c["PVY3"] + c["PVY4"] * dfz)) * c["LKYC"]
            shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gs * c["LKYC"]
        else:
            kyg0 = fz * (c["PKY6"] + c["PKY7"] * dfz) * (1 + c["PPY5"] * dpi) * c["LKYC"]  # 4.E30
            # 4.E27 with zeta0 = 1, zeta4 = 1
            shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + (kyg0 * gs - svyg) / (kya + EPS * _sign1(kya))
        svy = fz * (c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] * b["LMUY_prime"] + svyg  # 4.E29
        ay = b["alpha_star"] + shy  # 4.E20
        cy = c["PCY1"] * c["LCY"]  # 4.E21
        muy = ((c["PDY1"] + c["PDY2"] * dfz) * (1 + c["PPY3"] * dpi + c["PPY4"] * dpi**2)
               * (1 - c["PDY3"] * gs**2) * b["LMUY_star"])  # 4.E23
        dy = muy * fz  # 4.E22
        ey = ((c["PEY1"] + c["PEY2"] * dfz)
              * (1 + c["PEY5"] * gs**2 - (c["PEY3"] + c["PEY4"] * gs) * _sign1(ay)) * c["LEY"])  # 4.E24
        ey = min(ey, 1.0)  # limits check
        by = kya / (cy * dy + EPS * _sign1(dy))  # 4.E26
        fy0 = dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy  # 4.E19
        if fz == 0:
            muy = 0.0
        return {"Fy0": fy0, "muy": muy, "Kya": kya, "SHy": shy, "SVy": svy, "By": by, "Cy": cy}

    # ---------------------------------------------------------------- Mz0
    def _mz0(self, b, fy):
        c = self.c
        dfz, dpi, fz0p = b["dfz"], b["dpi"], b["Fz0p"]
        gs, g = b["gamma_star"], b["gamma"]
        fz = max(b["Fz"], c["FZMIN"]) if b["Fz"] > 0 else 0.0  # Fz_lowLimit
        r0 = c["UNLOADED_RADIUS"]
        lmuy_s = b["LMUY_star"]
        sht = c["QHZ1"] + c["QHZ2"] * dfz + (c["QHZ3"] + c["QHZ4"] * dfz) * gs  # 4.E35
        kya = fy["Kya"]
        kyap = kya + EPS * _sign1(kya)  # 4.E39
        shf = fy["SHy"] + fy["SVy"] / kyap  # 4.E38
        ar = b["alpha_star"] + shf  # 4.E37
        at = b["alpha_star"] + sht  # 4.E34
        # (A60): gamma, not |gamma|, in the QDZ3 term
        dt = ((c["QDZ1"] + c["QDZ2"] * dfz) * (1 - c["PPZ1"] * dpi) * (1 + c["QDZ3"] * g + c["QDZ4"] * g**2)
              * fz * (r0 / fz0p) * c["LTR"])
        # (A58)
        bt = ((c["QBZ1"] + c["QBZ2"] * dfz + c["QBZ3"] * dfz**2) * (1 + c["QBZ4"] * g + c["QBZ5"] * abs(g))
              * c["LKY"] / lmuy_s)
        ct = c["QCZ1"]  # 4.E41
        et = (c["QEZ1"] + c["QEZ2"] * dfz + c["QEZ3"] * dfz**2) * (
            1 + (c["QEZ4"] + c["QEZ5"] * gs) * (2 / math.pi) * math.atan(bt * ct * at))  # 4.E44
        et = min(et, 1.0)  # limits check
        ca = math.cos(b["alpha_prime"])
        t0 = dt * math.cos(ct * math.atan(bt * at - et * (bt * at - math.atan(bt * at)))) * ca  # 4.E33
        fy0_sub0 = self._fy0(b, 0.0)["Fy0"]  # Fy0 at gamma = phi = 0 (Fz not low-limited)
        mzo_p = -t0 * fy0_sub0  # 4.E32
        dr = (fz * r0 * ((c["QDZ6"] + c["QDZ7"] * dfz) * c["LRES"]
                         + ((c["QDZ8"] + c["QDZ9"] * dfz) * (1 + c["PPZ2"] * dpi)
                            + (c["QDZ10"] + c["QDZ11"] * dfz) * abs(gs)) * gs * c["LKZC"])
              * lmuy_s * _sign(b["Vcx"]) * math.cos(b["alpha_star"]))  # 4.E47 (zeta = 1)
        br = c["QBZ9"] * c["LKY"] / lmuy_s + c["QBZ10"] * fy["By"] * fy["Cy"]  # 4.E45
        cr = 1.0  # 4.E46 (zeta7 = 1)
        mzr0 = dr * math.cos(cr * math.atan(br * ar)) * ca  # 4.E36
        return mzo_p + mzr0, {"ar": ar, "at": at, "Dr": dr, "Cr": cr, "Br": br, "Dt": dt,
                              "Ct": ct, "Bt": bt, "Et": et, "Kyap": kyap}

    # ---------------------------------------------------------------- Fx, Fy
    def _gxa(self, b):
        c = self.c
        cxa = c["RCX1"]  # 4.E55
        exa = c["REX1"] + c["REX2"] * b["dfz"]  # 4.E56 (clip commented out in Solver.m)
        if self.exa_cap:
            exa = min(exa, 1.0)
        shxa = c["RHX1"]  # 4.E57
        bxa = ((c["RBX1"] + c["RBX3"] * b["gamma_star"] ** 2) * math.cos(math.atan(c["RBX2"] * b["kappa"]))
               * c["LXAL"])  # 4.E54
        a_s = b["alpha_star"] + shxa  # 4.E53
        g0 = math.cos(cxa * math.atan(bxa * shxa - exa * (bxa * shxa - math.atan(bxa * shxa))))  # 4.E52
        return math.cos(cxa * math.atan(bxa * a_s - exa * (bxa * a_s - math.atan(bxa * a_s)))) / g0  # 4.E51

    def _fy(self, b, fy0, muy, gamma_star):
        c = self.c
        dfz, k, a_s, gs = b["dfz"], b["kappa"], b["alpha_star"], gamma_star
        dvyk = (muy * b["Fz"] * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gs)
                * math.cos(math.atan(c["RVY4"] * a_s)))  # 4.E67
        svyk = dvyk * math.sin(c["RVY5"] * math.atan(c["RVY6"] * k)) * c["LVYKA"]  # 4.E66
        shyk = c["RHY1"] + c["RHY2"] * dfz  # 4.E65
        eyk = min(c["REY1"] + c["REY2"] * dfz, 1.0)  # 4.E64 (limits check)
        cyk = c["RCY1"]  # 4.E63
        byk = (c["RBY1"] + c["RBY4"] * gs**2) * math.cos(math.atan(c["RBY2"] * (a_s - c["RBY3"]))) * c["LYKA"]  # 4.E62
        ks = k + shyk  # 4.E61
        g0 = math.cos(cyk * math.atan(byk * shyk - eyk * (byk * shyk - math.atan(byk * shyk))))  # 4.E60
        gyk = math.cos(cyk * math.atan(byk * ks - eyk * (byk * ks - math.atan(byk * ks)))) / g0  # 4.E59
        return gyk * fy0 + svyk, gyk, svyk  # 4.E58

    # ---------------------------------------------------------------- all
    def evaluate(self, kappa, alpha, fz, gamma=0.0, p=None, vcx=None):
        c = self.c
        p = c["INFLPRES"] if p is None else p
        vcx = c["LONGVL"] if vcx is None else vcx
        b = self._basic(kappa, alpha, fz, gamma, p, vcx)
        fx0, _mux, kxk = self._fx0(b)
        fy = self._fy0(b, b["gamma_star"])
        mz0, m = self._mz0(b, fy)
        fx = self._gxa(b) * fx0  # 4.E50
        fyc, _gyk, svyk = self._fy(b, fy["Fy0"], fy["muy"], b["gamma_star"])
        # calculateMz
        dfz, r0 = b["dfz"], c["UNLOADED_RADIUS"]
        ratio2 = (kxk / m["Kyap"]) ** 2 * kappa**2
        ar_eq = math.atan(math.sqrt(math.tan(m["ar"]) ** 2 + ratio2)) * _sign(m["ar"])  # (A54)
        at_eq = math.atan(math.sqrt(math.tan(m["at"]) ** 2 + ratio2)) * _sign(m["at"])  # (A55)
        s = (r0 * (c["SSZ1"] + c["SSZ2"] * (fyc / c["FNOMIN"]) + (c["SSZ3"] + c["SSZ4"] * dfz) * gamma)
             * c["LS"])  # (A56)
        mzr = m["Dr"] * math.cos(m["Cr"] * math.atan(m["Br"] * ar_eq))  # 4.E75 (no cos(alpha'))
        sub0 = self._fy0(b, 0.0)
        # Gyk evaluated with the *actual* gamma_star (Solver.m: "better match with TNO")
        _, gyk_sub0, svyk_sub0 = self._fy(b, sub0["Fy0"], sub0["muy"], b["gamma_star"])
        fy_p = gyk_sub0 * sub0["Fy0"]  # 4.E74
        bt, ct, et = m["Bt"], m["Ct"], m["Et"]
        t = (m["Dt"] * math.cos(ct * math.atan(bt * at_eq - et * (bt * at_eq - math.atan(bt * at_eq))))
             * math.cos(b["alpha_prime"]))  # 4.E73
        t *= c["LFZO"]  # MFeval: empirically matches TNO
        if self.mf52:
            svyk_mz = svyk_sub0 if self.mz52 == "4.0.0" else svyk
            mz = -t * (fyc - svyk_mz) + mzr + s * fx
        else:
            mz = -t * fy_p + mzr + s * fx  # 4.E71, 4.E72
        return {"Fx0": fx0, "Fy0": fy["Fy0"], "Mz0": mz0, "Fx": fx, "Fy": fyc, "Mz": mz}


# ====================================================================== tests
KAPPAS = np.linspace(-0.3, 0.3, 13)
ALPHAS = np.linspace(-0.2, 0.2, 9)
LOADS = (2000.0, 6752.0, 10000.0)
RTOL, ATOL = 1e-9, 1e-6  # observed agreement is ~1e-15 relative


@pytest.fixture(scope="module")
def ref61():
    return MFevalRef(SAMPLE_TIR_61)


@pytest.fixture(scope="module")
def mf61():
    return MagicFormula.from_tir(SAMPLE_TIR_61)


def _grid():
    k, a, f = np.meshgrid(KAPPAS, ALPHAS, LOADS, indexing="ij")
    return k.ravel(), a.ravel(), f.ravel()


def _ref_table(ref, k, a, f, **kw):
    rows = [ref.evaluate(float(x), float(y), float(z), **kw) for x, y, z in zip(k, a, f)]
    return {n: np.array([r[n] for r in rows]) for n in rows[0]}


@pytest.mark.parametrize("pressure", [260000.0, 220000.0])
@pytest.mark.parametrize("camber", [0.0, 0.05])
def test_mf61_forces_match_mfeval(ref61, mf61, camber, pressure):
    k, a, f = _grid()
    vx = ref61.c["LONGVL"]
    r = _ref_table(ref61, k, a, f, gamma=camber, p=pressure, vcx=vx)
    kw = dict(camber=camber, pressure_pa=pressure, speed_mps=vx)
    comb = mf61.forces(k, a, f, **kw)
    pure = mf61.forces(k, a, f, combined=False, **kw)
    for got, name in ((comb.fx, "Fx"), (comb.fy, "Fy"), (comb.mz, "Mz"),
                      (pure.fx, "Fx0"), (pure.fy, "Fy0"), (pure.mz, "Mz0")):
        np.testing.assert_allclose(got, r[name], rtol=RTOL, atol=ATOL, err_msg=name)


@pytest.mark.parametrize("pressure", [260000.0, 220000.0])
@pytest.mark.parametrize("camber", [0.0, 0.05])
def test_mf61_pure_methods_match_mfeval(ref61, mf61, camber, pressure):
    vx = ref61.c["LONGVL"]
    kw = dict(camber=camber, pressure_pa=pressure, speed_mps=vx)
    for fz in LOADS:
        fx0 = mf61.pure_fx(KAPPAS, fz, **kw)
        fy0 = mf61.pure_fy(ALPHAS, fz, **kw)
        mz0 = mf61.pure_mz(ALPHAS, fz, **kw)
        # Fx0 does not depend on alpha, Fy0/Mz0 not on kappa (MFeval: Vc from alpha only)
        rfx = [ref61.evaluate(float(x), 0.0, fz, gamma=camber, p=pressure, vcx=vx)["Fx0"] for x in KAPPAS]
        rfy = [ref61.evaluate(0.0, float(x), fz, gamma=camber, p=pressure, vcx=vx) for x in ALPHAS]
        np.testing.assert_allclose(fx0, rfx, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(fy0, [d["Fy0"] for d in rfy], rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(mz0, [d["Mz0"] for d in rfy], rtol=RTOL, atol=ATOL)


def test_mf61_default_speed_close_to_mfeval(ref61, mf61):
    # Without speed_mps tirenet uses cos(alpha) for cos(alpha') (4.E6); MFeval uses
    # Vcx/(Vc + 1e-6), a relative difference of about 1e-6/Vc (~6e-8 at LONGVL).
    k, a, f = _grid()
    r = _ref_table(ref61, k, a, f, gamma=0.05)
    got = mf61.forces(k, a, f, camber=0.05)
    for arr, name in ((got.fx, "Fx"), (got.fy, "Fy"), (got.mz, "Mz")):
        np.testing.assert_allclose(arr, r[name], rtol=1e-6, atol=1e-6, err_msg=name)


def test_mf61_sign_convention(ref61, mf61):
    # ISO-W as in MFeval: Fx has the sign of kappa, Fy opposes alpha, Mz > 0 for
    # small positive alpha. The RIGHT file is evaluated as measured (no mirroring).
    assert not mf61.mirrored
    t = mf61.forces(np.array([0.1, -0.1, 0.0, 0.0]), np.array([0.0, 0.0, 0.03, -0.03]), 6752.0)
    assert t.fx[0] > 0 > t.fx[1]
    assert t.fy[2] < 0 < t.fy[3]
    assert t.mz[2] > 0 > t.mz[3]
    assert ref61.evaluate(0.0, 0.03, 6752.0)["Mz"] > 0


def test_mf61_mirrored_left(ref61):
    # Not an MFeval feature (MFeval ignores TYRESIDE): mounting the RIGHT tyre on the
    # left must give Fx(k, a, g) = Fx_R(k, -a, -g), Fy = -Fy_R(k, -a, -g), Mz = -Mz_R(k, -a, -g).
    m = MagicFormula.from_tir(SAMPLE_TIR_61, side="left")
    assert m.mirrored
    k, a, f = _grid()
    vx = ref61.c["LONGVL"]
    r = _ref_table(ref61, k, -a, f, gamma=-0.05, vcx=vx)
    got = m.forces(k, a, f, camber=0.05, speed_mps=vx)
    np.testing.assert_allclose(got.fx, r["Fx"], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got.fy, -r["Fy"], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got.mz, -r["Mz"], rtol=RTOL, atol=ATOL)


# ------------------------------------------------------------------ MF 5.2
@pytest.fixture(scope="module")
def mf52():
    return MagicFormula.from_tir(SAMPLE_TIR_52)


@pytest.mark.parametrize("camber", [0.0, 0.05])
def test_mf52_pure_and_lateral_match_mfeval(mf52, camber):
    ref = MFevalRef(SAMPLE_TIR_52)
    k, a, f = _grid()
    vx = ref.c["LONGVL"]
    r = _ref_table(ref, k, a, f, gamma=camber, vcx=vx)
    pure = mf52.forces(k, a, f, camber=camber, speed_mps=vx, combined=False)
    comb = mf52.forces(k, a, f, camber=camber, speed_mps=vx)
    for got, name in ((pure.fx, "Fx0"), (pure.fy, "Fy0"), (pure.mz, "Mz0"), (comb.fy, "Fy")):
        np.testing.assert_allclose(got, r[name], rtol=RTOL, atol=ATOL, err_msg=name)
    fz = np.array(LOADS)
    np.testing.assert_allclose(mf52.pure_fx(0.1, fz, camber=camber, speed_mps=vx),
                               [ref.evaluate(0.1, 0.0, x, gamma=camber, vcx=vx)["Fx0"] for x in LOADS],
                               rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("camber", [0.0, 0.05])
def test_mf52_combined_fx_exa_cap(mf52, camber):
    """Combined Fx (and, through s*Fx, Mz) differ from current MFeval where Exa > 1.

    The MF 5.2 sample has REX1 = -1.9815, REX2 = -4.552, so Exa = REX1 + REX2*dfz > 1
    for Fz < ~3250 N (here Fz = 2000 N: Exa = 1.604). tirenet caps Exa at 1 (book
    4.E56 "Exa <= 1", and an older MFeval Solver.m under useLimitsCheck); the current
    Solver.m has that clip commented out. tirenet is encoded here as: identical to
    MFeval with the cap, identical to current MFeval wherever Exa <= 1.
    """
    k, a, f = _grid()
    vx = 15.0
    capped = _ref_table(MFevalRef(SAMPLE_TIR_52, exa_cap=True), k, a, f, gamma=camber, vcx=vx)
    current = _ref_table(MFevalRef(SAMPLE_TIR_52), k, a, f, gamma=camber, vcx=vx)
    got = mf52.forces(k, a, f, camber=camber, speed_mps=vx)
    for arr, name in ((got.fx, "Fx"), (got.fy, "Fy"), (got.mz, "Mz")):
        np.testing.assert_allclose(arr, capped[name], rtol=RTOL, atol=ATOL, err_msg=name)
    c = mf52.coefficients
    dfz = (f - c["LFZO"] * c["FNOMIN"]) / (c["LFZO"] * c["FNOMIN"])
    ok = c["REX1"] + c["REX2"] * dfz <= 1.0
    assert ok.any() and (~ok).any()
    for arr, name in ((got.fx, "Fx"), (got.mz, "Mz")):
        np.testing.assert_allclose(arr[ok], current[name][ok], rtol=RTOL, atol=ATOL, err_msg=name)
    # where Exa > 1 the two really differ (by up to ~200 N, ~23 % of Fx, on this grid)
    diff = np.abs(got.fx - current["Fx"])[~ok]
    assert diff.max() > 100.0

@pytest.mark.parametrize("camber", [0.0, 0.05])
def test_mf52_combined_mz_mfeval4_and_legacy(camber):
    """MF 5.2 combined Mz: the default matches MFeval 4.0.0, ``mf52_mz="legacy"`` the older
    copy; they agree at zero camber and differ (by < 0.3 % of peak Mz) with camber."""
    k, a, f = _grid()
    vx = 15.0
    new = _ref_table(MFevalRef(SAMPLE_TIR_52, exa_cap=True), k, a, f, gamma=camber, vcx=vx)
    old = _ref_table(MFevalRef(SAMPLE_TIR_52, exa_cap=True, mz52="legacy"), k, a, f,
                     gamma=camber, vcx=vx)
    got_new = MagicFormula.from_tir(SAMPLE_TIR_52).forces(k, a, f, camber=camber, speed_mps=vx)
    got_old = MagicFormula.from_tir(SAMPLE_TIR_52, mf52_mz="legacy").forces(
        k, a, f, camber=camber, speed_mps=vx)
    np.testing.assert_allclose(got_new.mz, new["Mz"], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got_old.mz, old["Mz"], rtol=RTOL, atol=ATOL)
    diff = np.abs(got_new.mz - got_old.mz)
    if camber == 0.0:
        np.testing.assert_array_equal(got_new.mz, got_old.mz)
    else:
        assert diff.max() > 1e-3
        assert diff.max() < 0.003 * np.abs(got_old.mz).max()
        np.testing.assert_array_equal(diff[k == 0.0], 0.0)
