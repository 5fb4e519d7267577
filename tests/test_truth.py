"""The truth firewall record (tirenet.truth)."""

import pytest

from tirenet.truth import Truth, TruthAccessError, in_scoring, reads_outside_scoring, scoring


def test_truth_reads_only_inside_scoring():
    reads_outside_scoring()
    t = Truth("Sim", speed_mps=10.0)
    with pytest.raises(TruthAccessError, match="speed_mps"):
        _ = t.speed_mps
    with scoring():
        assert in_scoring() and t.speed_mps == 10.0
        with scoring():
            assert t.speed_mps == 10.0
        assert in_scoring()
    assert not in_scoring()
    t.update(speed_mps=5.0)
    with scoring():
        assert t.speed_mps == 5.0
    assert reads_outside_scoring() == [("Sim", "speed_mps")]
    assert reads_outside_scoring() == []


def test_truth_counting_mode_and_guards():
    t = Truth("Sim", mu=0.3)
    t.set_strict(False)
    assert t.mu == 0.3
    assert reads_outside_scoring() == [("Sim", "mu")]
    with pytest.raises(AttributeError):
        t.mu = 1.0
    with pytest.raises(AttributeError):
        _ = t.nothing
    assert t.fields() == ("mu",)
