"""benchmarks/abs_phase_loss.py: the phase split of the distance lost adds up to the stop."""

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "abs_phase_loss.py"


def _module():
    spec = importlib.util.spec_from_file_location("abs_phase_loss", _PATH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_phases_add_up_to_the_excess_plus_the_bounds_dead_time():
    """The deficit integral over the three phases is the distance beyond the bound plus the
    dead time the bound charges at v0 (both measure the stop against a_bound), to within
    the stop's last sample and the bound's ramp approximation (1 % of the bound)."""
    r = _module().stop_phases("dry_asphalt", "oracle", 0, 60.0)
    total = r["first_m"] + r["steady_m"] + r["end_m"]
    assert total == pytest.approx(r["excess_m"] + r["dead_time_m"], abs=0.01 * r["bound_m"])
    # the first second carries the first rise: at least the bound's dead time is lost there
    assert r["first_m"] > 0.5 * r["dead_time_m"]


def test_design_studies_refuse_report_seeds(monkeypatch):
    mod = _module()
    monkeypatch.setattr("sys.argv", ["abs_phase_loss.py", "--seeds", "1000-1001"])
    with pytest.raises(SystemExit, match="tuning seeds"):
        mod.main()
