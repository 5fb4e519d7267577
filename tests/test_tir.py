"""Tests of the ``.tir`` property-file reader (tirenet.tire.tir)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tirenet.tire.tir import (
    REQUIRED_SECTIONS,
    SAMPLE_TIR_52,
    SAMPLE_TIR_61,
    TirFile,
    TirFormatError,
    read_tir,
)

# A small, valid MF 6.1 file; the bad-file tests edit it one problem at a time.
MINIMAL_TIR = """\
[MDI_HEADER]
FILE_TYPE = 'tir'
$ a full-line comment
[UNITS]
LENGTH = 'meter'
FORCE = 'newton'
ANGLE = 'radians'
MASS = 'kg'
TIME = 'second'
[MODEL]
FITTYP = 61            $ Magic Formula version
TYRESIDE = 'RIGHT'
[DIMENSION]
UNLOADED_RADIUS = 0.3
[OPERATING_CONDITIONS]
NOMPRES = 220000
[VERTICAL]
FNOMIN = 4000
[INERTIA]
MASS = 9.3
[LONGITUDINAL_COEFFICIENTS]
PCX1 = 1.6
PDX1 = 1.1
PKX1 = 20
[LATERAL_COEFFICIENTS]
PCY1 = 1.3
PDY1 = 1.0
PKY1 = -20
PKY2 = 1.5
[ALIGNING_COEFFICIENTS]
QBZ1 = 10
QCZ1 = 1.1
QDZ1 = 0.1
"""


def write(tmp_path: Path, text: str, name: str = "tyre.tir") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def replace_line(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def error_of(tmp_path: Path, text: str) -> TirFormatError:
    path = write(tmp_path, text)
    with pytest.raises(TirFormatError) as info:
        read_tir(path)
    assert str(path) in str(info.value), "the message must name the file"
    return info.value


# ---- the shipped sample files -------------------------------------------------------------

@pytest.mark.parametrize(
    ("path", "fittyp", "version"), [(SAMPLE_TIR_61, 61, "6.1"), (SAMPLE_TIR_52, 6, "5.2")]
)
def test_sample_files_load(path: Path, fittyp: int, version: str) -> None:
    assert path.is_file()
    tir = read_tir(path)
    assert isinstance(tir, TirFile)
    assert tir.path == path
    assert tir.fittyp == fittyp
    assert tir.version == version
    for section in REQUIRED_SECTIONS:
        assert section in tir.sections
    coeffs = tir.coefficients()
    assert coeffs["FNOMIN"] == tir.get("VERTICAL", "FNOMIN")
    assert all(isinstance(v, float) for v in coeffs.values())
    assert "MASS" not in coeffs or isinstance(coeffs["MASS"], float)


def test_sample_61_values_and_mass_twice() -> None:
    tir = read_tir(SAMPLE_TIR_61)
    assert tir.get("UNITS", "MASS") == "kg"            # a string in [UNITS] ...
    assert tir.get("INERTIA", "MASS") == 17.451        # ... and a number in [INERTIA]
    assert tir.get("VERTICAL", "FNOMIN") == 6752.0
    assert tir.get("LATERAL_COEFFICIENTS", "PKY1") == -28.3155
    assert tir.get("MODEL", "TYRESIDE") == "RIGHT"
    assert tir.tyreside == "RIGHT"
    assert tir.get("mdi_header", "file_format") == "ASCII"   # case-insensitive look-up
    assert tir.coefficients()["MASS"] == 17.451
    assert tir.line_of("VERTICAL", "FNOMIN") is not None


def test_sample_52_shape_table_and_crlf() -> None:
    assert b"\r\n" in SAMPLE_TIR_52.read_bytes()      # the sample file has CRLF line ends
    tir = read_tir(SAMPLE_TIR_52)
    shape = tir.tables["SHAPE"]
    assert shape.shape == (4, 2)
    np.testing.assert_array_equal(shape, [[1.0, 0.0], [1.0, 0.4], [1.0, 0.9], [0.9, 1.0]])
    assert tir.table_columns["SHAPE"] == ("radial", "width")
    assert tir.get("LONGITUDINAL_COEFFICIENTS", "PHX1") == pytest.approx(8.731e-5)
    assert tir.get("UNITS", "MASS") == "kg"
    assert tir.tyreside is None
    assert tir.get("OPERATING_CONDITIONS", "NOMPRES", None) is None


def test_get_default_and_missing_key() -> None:
    tir = read_tir(SAMPLE_TIR_61)
    assert tir.get("VERTICAL", "NO_SUCH_KEY", 1.5) == 1.5
    assert tir.get("NO_SUCH_SECTION", "X", None) is None
    with pytest.raises(KeyError, match="NO_SUCH_KEY"):
        tir.get("VERTICAL", "NO_SUCH_KEY")


def test_syntax_variants(tmp_path: Path) -> None:
    text = MINIMAL_TIR + (
        "[EXTRA]\n"
        "\tTABBED\t=\t1.5E-3\t! bang comment\n"
        "FORTRAN_EXP = 2.5D+2\n"
        "NEGATIVE = -.5e1\n"
        "INTEGER = 42 $ trailing comment\n"
        "QUOTED_DOLLAR = 'a $ is not a comment here'   $ but this is\n"
        "DOUBLE_QUOTED = \"x ! y\"\n"
        "   \n"
        "[TABLE]\n"
        "{a b c}\n"
        " 1 2 3\n"
        "\t4\t5\t6   $ commented row\n"
    )
    tir = read_tir(write(tmp_path, text.replace("\n", "\r\n")))
    extra = tir.sections["EXTRA"]
    assert extra["TABBED"] == 1.5e-3
    assert extra["FORTRAN_EXP"] == 250.0
    assert extra["NEGATIVE"] == -5.0
    assert extra["INTEGER"] == 42.0
    assert extra["QUOTED_DOLLAR"] == "a $ is not a comment here"
    assert extra["DOUBLE_QUOTED"] == "x ! y"
    np.testing.assert_array_equal(tir.tables["TABLE"], [[1, 2, 3], [4, 5, 6]])
    assert tir.table_columns["TABLE"] == ("a", "b", "c")


def test_scaling_section_may_be_absent(tmp_path: Path) -> None:
    tir = read_tir(write(tmp_path, MINIMAL_TIR))
    assert "SCALING_COEFFICIENTS" not in tir.sections


def test_same_value_repeated_in_a_section_is_accepted(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "FNOMIN = 4000\n", "FNOMIN = 4000\nFNOMIN = 4000.0\n")
    assert read_tir(write(tmp_path, text)).get("VERTICAL", "FNOMIN") == 4000.0


# ---- bad files ----------------------------------------------------------------------------

def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.tir"
    with pytest.raises(TirFormatError, match="file not found") as info:
        read_tir(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError)


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(TirFormatError, match="directory"):
        read_tir(tmp_path)


@pytest.mark.parametrize("section", REQUIRED_SECTIONS)
def test_missing_required_section(tmp_path: Path, section: str) -> None:
    text = replace_line(MINIMAL_TIR, f"[{section}]\n", "[RENAMED_SECTION]\n")
    err = error_of(tmp_path, text)
    assert f"missing required section(s) [{section}]" in str(err)


def test_bad_number(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "PCX1 = 1.6", "PCX1 = 1.5x")
    err = error_of(tmp_path, text)
    assert "key PCX1" in str(err)
    assert "'1.5x' is neither a number nor a quoted string" in str(err)
    assert err.line == text.splitlines().index("PCX1 = 1.5x") + 1
    assert f":{err.line}:" in str(err)


@pytest.mark.parametrize("value", ["nan", "inf", "-Infinity", "1e999"])
def test_non_finite_number(tmp_path: Path, value: str) -> None:
    err = error_of(tmp_path, replace_line(MINIMAL_TIR, "PDX1 = 1.1", f"PDX1 = {value}"))
    assert "non-finite number" in str(err)
    assert "PDX1" in str(err)


def test_unknown_fittyp(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "FITTYP = 61", "FITTYP = 7")
    err = error_of(tmp_path, text)
    message = str(err)
    assert "unknown FITTYP 7" in message
    for supported in ("6 (MF 5.2)", "21 (MF 5.2)", "61 (MF 6.1)", "62 (MF 6.2)"):
        assert supported in message
    assert err.line == next(n for n, ln in enumerate(text.splitlines(), 1) if "FITTYP" in ln)


def test_non_integer_fittyp(tmp_path: Path) -> None:
    err = error_of(tmp_path, replace_line(MINIMAL_TIR, "FITTYP = 61", "FITTYP = 61.5"))
    assert "FITTYP must be an integer" in str(err)


def test_missing_fittyp(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "FITTYP = 61            $ Magic Formula version\n", "")
    err = error_of(tmp_path, text)
    assert "missing FITTYP in [MODEL]" in str(err)


def test_garbage_line(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "PKX1 = 20\n", "PKX1 = 20\nthis is not tir syntax\n")
    err = error_of(tmp_path, text)
    assert "cannot parse line 'this is not tir syntax'" in str(err)
    assert err.line == text.splitlines().index("this is not tir syntax") + 1


def test_key_before_first_section(tmp_path: Path) -> None:
    err = error_of(tmp_path, "ORPHAN = 1\n" + MINIMAL_TIR)
    assert "ORPHAN appears before the first [SECTION]" in str(err)
    assert err.line == 1


@pytest.mark.parametrize(
    ("line", "expected"),
    [("LENGTH = 'mm'", "LENGTH = 'mm' is not supported"),
     ("FORCE = 'kN'", "FORCE = 'kN' is not supported"),
     ("ANGLE = 'deg'", "ANGLE = 'deg' is not supported")],
)
def test_non_si_units(tmp_path: Path, line: str, expected: str) -> None:
    key = line.split()[0]
    original = {"LENGTH": "LENGTH = 'meter'", "FORCE": "FORCE = 'newton'",
                "ANGLE": "ANGLE = 'radians'"}[key]
    err = error_of(tmp_path, replace_line(MINIMAL_TIR, original, line))
    assert expected in str(err)
    assert "no unit conversion" in str(err)


def test_unterminated_quote(tmp_path: Path) -> None:
    err = error_of(tmp_path, replace_line(MINIMAL_TIR, "TYRESIDE = 'RIGHT'", "TYRESIDE = 'RIGHT"))
    assert "unterminated quoted string" in str(err)


def test_empty_value(tmp_path: Path) -> None:
    err = error_of(tmp_path, replace_line(MINIMAL_TIR, "PKX1 = 20", "PKX1 ="))
    assert "key PKX1 has no value" in str(err)


def test_conflicting_value_in_one_section(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "FNOMIN = 4000\n", "FNOMIN = 4000\nFNOMIN = 5000\n")
    err = error_of(tmp_path, text)
    assert "FNOMIN set twice in [VERTICAL] with different values" in str(err)


def test_ragged_table(tmp_path: Path) -> None:
    err = error_of(tmp_path, MINIMAL_TIR + "[SHAPE]\n{radial width}\n1.0 0.0\n1.0 0.4 9\n")
    assert "table [SHAPE] row has 3 columns, expected 2" in str(err)


def test_coefficients_conflict_between_sections(tmp_path: Path) -> None:
    text = replace_line(MINIMAL_TIR, "QDZ1 = 0.1\n", "QDZ1 = 0.1\nPCX1 = 1.7\n")
    tir = read_tir(write(tmp_path, text))        # reading is fine: values are per section
    assert tir.get("LONGITUDINAL_COEFFICIENTS", "PCX1") == 1.6
    assert tir.get("ALIGNING_COEFFICIENTS", "PCX1") == 1.7
    with pytest.raises(TirFormatError, match="key PCX1 has two different values") as info:
        tir.coefficients()
    assert "[LONGITUDINAL_COEFFICIENTS]" in str(info.value)
    assert "[ALIGNING_COEFFICIENTS]" in str(info.value)


def test_coefficients_skip_units_and_header(tmp_path: Path) -> None:
    coeffs = read_tir(write(tmp_path, MINIMAL_TIR)).coefficients()
    assert coeffs["MASS"] == 9.3          # from [INERTIA]; [UNITS] MASS is a string anyway
    assert "FILE_TYPE" not in coeffs and "TYRESIDE" not in coeffs
    assert coeffs["FITTYP"] == 61.0
