"""Reader for TNO/ADAMS ``.tir`` Magic Formula tyre property files.

A ``.tir`` file is a plain-text INI-like file::

    [MDI_HEADER]
    FILE_TYPE                ='tir'
    $---------------------------------------------------------------- units
    [UNITS]
    LENGTH                   ='meter'
    [MODEL]
    FITTYP                   = 61          $Magic Formula version number
    [SHAPE]
    {radial width}
     1.0    0.0
     1.0    0.4

What the reader understands
---------------------------
- ``[SECTION]`` headers (names are stored upper-case);
- ``KEY = value`` lines (keys are stored upper-case); a value is a number
  (integer, decimal, E-notation, Fortran ``D`` exponents) or a quoted string
  (``'...'`` or ``"..."``);
- comments starting with ``$`` or ``!`` anywhere on a line, except inside a
  quoted string;
- blank lines, tabs, CRLF line ends, UTF-8 or Latin-1 text;
- table blocks such as the MF 5.2 ``[SHAPE]`` block: an optional ``{col col}``
  header line followed by rows of numbers, stored as a 2-D ``numpy`` array
  in :attr:`TirFile.tables` (column names in :attr:`TirFile.table_columns`).

Keys may repeat across sections (``MASS`` is the string ``'kg'`` in
``[UNITS]`` and a number in ``[INERTIA]``), so values are kept per section.
A key repeated *within* a section with the same value is accepted; with a
different value it is an error (the file is ambiguous).

What is checked (:class:`TirFormatError`, a ``ValueError``, whose message
names the file, the line where there is one, and the problem)
-------------------------------------------------------------------------
- the file is missing or unreadable;
- a line is neither a section header, a comment, ``KEY = value`` nor a table
  row; a ``KEY = value`` line before the first section;
- a value that is neither a number nor a quoted string (``PCX1 = 1.5x``),
  an empty value, or a non-finite number (``nan``, ``inf``, ``1e999``);
- a table row whose column count differs from the header or earlier rows;
- a missing required section (see :data:`REQUIRED_SECTIONS`);
  ``[SCALING_COEFFICIENTS]`` may be absent (all scale factors are then 1);
- a missing or non-integer ``FITTYP`` in ``[MODEL]``, or one not in
  :data:`SUPPORTED_FITTYP`;
- units in ``[UNITS]`` other than meter / newton / radians / kg / second
  (and pascal for an optional ``PRESSURE`` entry): no unit conversion is
  done, so such files are rejected rather than misread. A file without a
  ``[UNITS]`` section is taken to be in SI units.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

__all__ = [
    "REQUIRED_SECTIONS",
    "SAMPLE_TIR_52",
    "SAMPLE_TIR_61",
    "SUPPORTED_FITTYP",
    "TirFile",
    "TirFormatError",
    "read_tir",
]

_DATA_DIR: Final = Path(__file__).parent / "data"

#: MF 6.1 sample file shipped with tirenet (from MFeval, BSD-3; FITTYP 61).
SAMPLE_TIR_61: Final[Path] = _DATA_DIR / "MagicFormula61_Parameters.tir"
#: MF 5.2 sample file shipped with tirenet (from MFeval, BSD-3; FITTYP 6, has ``[SHAPE]``).
SAMPLE_TIR_52: Final[Path] = _DATA_DIR / "MagicFormula52_Parameters.tir"

#: Sections every Magic Formula file must contain.
REQUIRED_SECTIONS: Final[tuple[str, ...]] = (
    "MODEL",
    "DIMENSION",
    "VERTICAL",
    "LONGITUDINAL_COEFFICIENTS",
    "LATERAL_COEFFICIENTS",
    "ALIGNING_COEFFICIENTS",
)

#: FITTYP code -> Magic Formula version.
SUPPORTED_FITTYP: Final[Mapping[int, str]] = {6: "5.2", 21: "5.2", 61: "6.1", 62: "6.2"}

#: Sections that are not model coefficients (left out of :meth:`TirFile.coefficients`).
_NON_COEFFICIENT_SECTIONS: Final = frozenset({"UNITS", "MDI_HEADER"})

#: Accepted spellings (lower-case) of the SI units, per ``[UNITS]`` key.
_SI_UNITS: Final[Mapping[str, frozenset[str]]] = {
    "LENGTH": frozenset({"meter", "metre", "m"}),
    "FORCE": frozenset({"newton", "n"}),
    "ANGLE": frozenset({"radians", "radian", "rad"}),
    "MASS": frozenset({"kg", "kilogram"}),
    "TIME": frozenset({"second", "sec", "s"}),
    "PRESSURE": frozenset({"pascal", "pa"}),
}
_SI_NAMES: Final[Mapping[str, str]] = {
    "LENGTH": "meter",
    "FORCE": "newton",
    "ANGLE": "radians",
    "MASS": "kg",
    "TIME": "second",
    "PRESSURE": "pascal",
}

_SECTION_RE: Final = re.compile(r"^\[\s*([A-Za-z0-9_ ]+?)\s*\]$")
_KEY_VALUE_RE: Final = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")
_NUMBER_RE: Final = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?$")
_NONFINITE_RE: Final = re.compile(r"^[+-]?(?:nan|inf|infinity)$", re.IGNORECASE)
_TABLE_HEADER_RE: Final = re.compile(r"^\{(.*)\}$")


class TirFormatError(ValueError):
    """A ``.tir`` file is missing, unreadable or malformed.

    Parameters
    ----------
    path : str or Path
        The file concerned.
    problem : str
        What is wrong (and what was expected).
    line : int, optional
        1-based line number of the offending line, where there is one.
    """

    def __init__(self, path: str | Path, problem: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {problem}")


_MISSING: Final = object()


@dataclass(frozen=True)
class TirFile:
    """Contents of a ``.tir`` property file, kept per section.

    Use :func:`read_tir` to create one.

    Attributes
    ----------
    path : Path
        The file that was read.
    sections : dict[str, dict[str, float | str]]
        ``{SECTION: {KEY: value}}``; numbers are ``float``, quoted strings
        ``str`` (without the quotes). Names are upper-case.
    tables : dict[str, numpy.ndarray]
        Numeric table blocks (e.g. ``SHAPE``), each a 2-D float array of
        shape ``(n_rows, n_columns)``.
    table_columns : dict[str, tuple[str, ...]]
        Column names from the ``{...}`` header of each table (may be empty).
    fittyp : int
        The ``FITTYP`` code of ``[MODEL]``.
    version : str
        Magic Formula version: ``"5.2"`` (FITTYP 6 or 21), ``"6.1"`` (61) or
        ``"6.2"`` (62).
    """

    path: Path
    sections: dict[str, dict[str, float | str]]
    tables: dict[str, np.ndarray]
    table_columns: dict[str, tuple[str, ...]]
    fittyp: int
    version: str
    _lines: dict[tuple[str, str], int] = field(default_factory=dict, repr=False, compare=False)

    def get(self, section: str, key: str, default: object = _MISSING) -> float | str:
        """Value of ``key`` in ``section`` (case-insensitive).

        Parameters
        ----------
        section, key : str
            Section name (without brackets) and key.
        default : optional
            Returned when the section or key is absent; without it a
            ``KeyError`` naming the file, section and key is raised.

        Returns
        -------
        float or str
        """
        values = self.sections.get(section.upper(), {})
        value = values.get(key.upper(), _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                raise KeyError(f"{self.path}: no key {key.upper()} in section [{section.upper()}]")
            return default  # type: ignore[return-value]
        return value

    def line_of(self, section: str, key: str) -> int | None:
        """1-based line number where ``key`` of ``section`` was (last) set, if known."""
        return self._lines.get((section.upper(), key.upper()))

    @property
    def tyreside(self) -> str | None:
        """``TYRESIDE`` of ``[MODEL]`` upper-cased (``"LEFT"``/``"RIGHT"``), or ``None``."""
        value = self.get("MODEL", "TYRESIDE", None)
        return value.strip().upper() if isinstance(value, str) else None

    def coefficients(self) -> dict[str, float]:
        """Numeric keys of all coefficient sections merged into one dict.

        Every section except ``[UNITS]`` and ``[MDI_HEADER]`` contributes its
        numeric keys (string values such as ``TYRESIDE`` are left out).

        Returns
        -------
        dict[str, float]

        Raises
        ------
        TirFormatError
            If the same key has two different numeric values in two sections
            (the message names both sections and lines).
        """
        merged: dict[str, float] = {}
        origin: dict[str, str] = {}
        for section, values in self.sections.items():
            if section in _NON_COEFFICIENT_SECTIONS:
                continue
            for key, value in values.items():
                if isinstance(value, str):
                    continue
                if key in merged and merged[key] != value:
                    first = origin[key]
                    raise TirFormatError(
                        self.path,
                        f"key {key} has two different values: {merged[key]!r} in [{first}] "
                        f"(line {self.line_of(first, key)}) and {value!r} in [{section}]; "
                        "cannot merge the coefficients unambiguously",
                        self.line_of(section, key),
                    )
                merged[key] = value
                origin[key] = section
        return merged


def _strip_comment(line: str) -> str:
    """Remove a ``$`` or ``!`` comment that is not inside a quoted string."""
    quote: str | None = None
    for i, char in enumerate(line):
        if quote is not None:
            if char == quote:
                quote = None
        elif char in "'\"":
            quote = char
        elif char in "$!":
            return line[:i]
    return line


def _parse_number(text: str, path: Path, lineno: int, what: str) -> float:
    """Parse a finite number written in ``.tir`` syntax, else raise."""
    if _NONFINITE_RE.match(text):
        raise TirFormatError(path, f"{what}: non-finite number {text!r}", lineno)
    if not _NUMBER_RE.match(text):
        raise TirFormatError(
            path, f"{what}: {text!r} is neither a number nor a quoted string", lineno
        )
    value = float(text.replace("d", "e").replace("D", "e"))
    if not math.isfinite(value):
        raise TirFormatError(path, f"{what}: non-finite number {text!r} (overflows)", lineno)
    return value


def _parse_value(raw: str, path: Path, lineno: int, key: str) -> float | str:
    """Parse the right-hand side of ``KEY = value``."""
    text = raw.strip()
    if not text:
        raise TirFormatError(path, f"key {key} has no value", lineno)
    if text[0] in "'\"":
        quote = text[0]
        end = text.find(quote, 1)
        if end == -1:
            raise TirFormatError(path, f"key {key}: unterminated quoted string {text!r}", lineno)
        if text[end + 1 :].strip():
            raise TirFormatError(
                path, f"key {key}: unexpected text after quoted string in {text!r}", lineno
            )
        return text[1:end].strip()
    return _parse_number(text, path, lineno, f"key {key}")


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise TirFormatError(path, "file not found") from None
    except IsADirectoryError:
        raise TirFormatError(path, "is a directory, not a .tir file") from None
    except OSError as exc:
        raise TirFormatError(path, f"cannot read file: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def read_tir(path: str | Path) -> TirFile:
    """Read and validate a Magic Formula ``.tir`` property file.

    Parameters
    ----------
    path : str or Path
        The ``.tir`` file.

    Returns
    -------
    TirFile

    Raises
    ------
    TirFormatError
        For a missing/unreadable file or any of the format problems listed
        in the module docstring.

    Examples
    --------
    >>> tir = read_tir(SAMPLE_TIR_61)
    >>> tir.version, tir.get("VERTICAL", "FNOMIN")
    ('6.1', 6752.0)
    """
    path = Path(path)
    text = _read_text(path)

    sections: dict[str, dict[str, float | str]] = {}
    rows: dict[str, list[list[float]]] = {}
    columns: dict[str, tuple[str, ...]] = {}
    lines: dict[tuple[str, str], int] = {}
    section_lines: dict[str, int] = {}
    current: str | None = None

    for lineno, raw_line in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw_line).strip()
        if not line:
            continue

        if match := _SECTION_RE.match(line):
            current = match.group(1).strip().upper().replace(" ", "_")
            sections.setdefault(current, {})
            section_lines.setdefault(current, lineno)
            continue

        if match := _KEY_VALUE_RE.match(line):
            key = match.group(1).upper()
            if current is None:
                raise TirFormatError(
                    path, f"key {key} appears before the first [SECTION] header", lineno
                )
            value = _parse_value(match.group(2), path, lineno, key)
            previous = sections[current].get(key, _MISSING)
            if previous is not _MISSING and previous != value:
                raise TirFormatError(
                    path,
                    f"key {key} set twice in [{current}] with different values "
                    f"({previous!r} on line {lines[(current, key)]}, then {value!r})",
                    lineno,
                )
            sections[current][key] = value
            lines[(current, key)] = lineno
            continue

        if match := _TABLE_HEADER_RE.match(line):
            if current is None:
                raise TirFormatError(
                    path, "table header before the first [SECTION] header", lineno
                )
            if current in rows:
                raise TirFormatError(
                    path, f"table header in [{current}] after its numeric rows", lineno
                )
            columns[current] = tuple(match.group(1).split())
            continue

        tokens = line.split()
        if all(_NUMBER_RE.match(t) or _NONFINITE_RE.match(t) for t in tokens):
            if current is None:
                raise TirFormatError(path, "numeric row before the first [SECTION] header", lineno)
            row = [_parse_number(t, path, lineno, f"table [{current}]") for t in tokens]
            expected = len(columns[current]) if columns.get(current) else None
            if current in rows:
                expected = len(rows[current][0])
            if expected is not None and len(row) != expected:
                raise TirFormatError(
                    path,
                    f"table [{current}] row has {len(row)} columns, expected {expected}",
                    lineno,
                )
            rows.setdefault(current, []).append(row)
            continue

        raise TirFormatError(
            path,
            f"cannot parse line {raw_line.strip()!r}: expected a [SECTION] header, "
            "KEY = value, a $ or ! comment, a {...} table header or a row of numbers",
            lineno,
        )

    # ---- structural validation -------------------------------------------------
    missing = [s for s in REQUIRED_SECTIONS if s not in sections]
    if missing:
        raise TirFormatError(
            path,
            "missing required section(s) " + ", ".join(f"[{s}]" for s in missing)
            + " (a Magic Formula file needs " + ", ".join(f"[{s}]" for s in REQUIRED_SECTIONS)
            + ")",
        )

    fittyp_value = sections["MODEL"].get("FITTYP", _MISSING)
    if fittyp_value is _MISSING:
        raise TirFormatError(
            path, "missing FITTYP in [MODEL] (the Magic Formula version number)",
            section_lines["MODEL"],
        )
    fittyp_line = lines[("MODEL", "FITTYP")]
    if isinstance(fittyp_value, str) or not float(fittyp_value).is_integer():
        raise TirFormatError(path, f"FITTYP must be an integer, got {fittyp_value!r}", fittyp_line)
    fittyp = int(fittyp_value)
    if fittyp not in SUPPORTED_FITTYP:
        supported = ", ".join(f"{k} (MF {v})" for k, v in SUPPORTED_FITTYP.items())
        raise TirFormatError(
            path, f"unknown FITTYP {fittyp}; supported FITTYP values are {supported}", fittyp_line
        )

    for key, value in sections.get("UNITS", {}).items():
        if key not in _SI_UNITS:
            continue
        if not isinstance(value, str) or value.strip().lower() not in _SI_UNITS[key]:
            raise TirFormatError(
                path,
                f"[UNITS] {key} = {value!r} is not supported: tirenet reads only SI files "
                f"({key} must be {_SI_NAMES[key]!r}) and does no unit conversion",
                lines[("UNITS", key)],
            )

    tables = {name: np.asarray(r, dtype=float) for name, r in rows.items()}
    for name in columns:
        tables.setdefault(name, np.empty((0, len(columns[name])), dtype=float))

    return TirFile(
        path=path,
        sections=sections,
        tables=tables,
        table_columns={name: columns.get(name, ()) for name in tables},
        fittyp=fittyp,
        version=SUPPORTED_FITTYP[fittyp],
        _lines=lines,
    )
