"""The YAML file of an evaluation sweep: which bench, the axes and their values.

::

    bench: abs                  # abs | esc | cmbs
    axes:                       # every combination of the values is one cell
      case: [dry_asphalt, packed_snow, dry_asphalt->packed_snow]
      controller: [bosch, friction_aware]
      friction_info: [none, oracle]
      plant: [nominal, population]   # population: the plant of the cell's seed
      seed: report              # the 20 report seeds 1000-1019 (the default); or a list
    options: {}                 # fixed options of the bench (cmbs: classifier)
    retries: 2                  # attempts after the first before a cell is recorded as failed

An axis left out takes its default (:data:`tirenet.sweep.cells.BENCHES`: the serial
bench's defaults; seeds: the report seeds). Unknown keys or axes, empty value lists and
values of the wrong type are :class:`~tirenet.errors.ConfigError` naming the file, the axis
and the value. Cells that the bench runs the same way are merged (ABS: Bosch-style and
locked wheels use no friction information, so their ``friction_info`` is ``none``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tirenet.errors import ConfigError, InputError
from tirenet.sweep.cells import BENCHES

__all__ = ["EvalSweep", "load_eval_sweep", "parse_eval_sweep", "cell_id", "read_yaml"]

_TOP_KEYS = ("bench", "axes", "options", "retries", "name")


def read_yaml(path: str | Path) -> Any:
    """The parsed YAML file (``yaml.safe_load``); a clear error when it cannot be read."""
    try:
        import yaml
    except ImportError as exc:  # pragma: no cover - the sweep extra installs it
        raise ConfigError("sweeps need PyYAML: pip install 'tirenet[sweep]'") from exc
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"sweep file not found: {str(p)!r}")
    try:
        return yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML ({' '.join(str(exc).split())})") from exc


def cell_id(bench: str, cell: dict[str, Any], options: dict[str, Any]) -> str:
    """A stable key of a cell (SHA-256 of its bench, axis values and options, 16 hex digits)."""
    blob = json.dumps({"bench": bench, "cell": cell, "options": options}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class EvalSweep:
    """A validated evaluation sweep.

    Attributes
    ----------
    bench : str
        ``"abs"``, ``"esc"`` or ``"cmbs"``.
    axes : dict
        Axis name -> tuple of values (every axis of the bench, defaults filled in).
    options : dict
        The bench's fixed options.
    retries : int
        Retries of a failed cell before it is recorded with its error.
    name : str
        A label (the file's stem by default).
    """

    bench: str
    axes: dict[str, tuple[Any, ...]]
    options: dict[str, Any]
    retries: int = 2
    name: str = "sweep"

    def cells(self) -> list[dict[str, Any]]:
        """Every cell (one dict of axis values each), in axis order, merged duplicates once."""
        spec = BENCHES[self.bench]
        names = list(self.axes)
        out, seen = [], set()
        for combo in itertools.product(*(self.axes[n] for n in names)):
            c = spec.normalize(dict(zip(names, combo)))
            key = cell_id(self.bench, c, self.options)
            if key not in seen:
                seen.add(key)
                out.append(c)
        return out


def parse_eval_sweep(data: Any, source: str = "sweep file") -> EvalSweep:
    """Validate a parsed YAML mapping (see the module doc) into an :class:`EvalSweep`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping with 'bench' and 'axes', got {type(data).__name__}")
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise ConfigError(f"{source}: unknown keys {unknown}; known: {list(_TOP_KEYS)}")
    bench = data.get("bench")
    if bench not in BENCHES:
        raise ConfigError(f"{source}: bench must be one of {sorted(BENCHES)}, got {bench!r}")
    spec = BENCHES[bench]
    raw_axes = data.get("axes") or {}
    if not isinstance(raw_axes, dict):
        raise ConfigError(f"{source}: axes must be a mapping axis -> list of values, got {raw_axes!r:.80}")
    bad = sorted(set(raw_axes) - set(spec.axes))
    if bad:
        raise ConfigError(f"{source}: unknown axis {bad[0]!r} for bench {bench!r}; known axes: {list(spec.axes)}")
    axes: dict[str, tuple[Any, ...]] = {}
    for name, ax in spec.axes.items():
        if name not in raw_axes:
            axes[name] = tuple(ax.check(v) for v in ax.default())
            continue
        vals = raw_axes[name]
        if name == "seed" and vals == "report":
            vals = list(ax.default())
        elif not isinstance(vals, list):
            vals = [vals]
        if not vals:
            raise ConfigError(f"{source}: axis {name!r} has no values ({ax.doc})")
        checked = []
        for v in vals:
            try:
                checked.append(ax.check(v))
            except InputError as exc:
                raise ConfigError(f"{source}: axis {name!r}: {exc}") from None
        if len(set(map(repr, checked))) != len(checked):
            raise ConfigError(f"{source}: axis {name!r} lists a value twice: {vals!r}")
        axes[name] = tuple(checked)
    raw_opts = data.get("options") or {}
    if not isinstance(raw_opts, dict):
        raise ConfigError(f"{source}: options must be a mapping, got {raw_opts!r:.80}")
    options = {}
    for k, v in raw_opts.items():
        if k not in spec.options:
            raise ConfigError(f"{source}: unknown option {k!r} for bench {bench!r}; known: {sorted(spec.options)}")
        try:
            options[k] = spec.options[k](v)
        except InputError as exc:
            raise ConfigError(f"{source}: option {k!r}: {exc}") from None
    retries = data.get("retries", 2)
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 10:
        raise ConfigError(f"{source}: retries must be an integer in 0..10, got {retries!r}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: name must be a non-empty string, got {name!r}")
    return EvalSweep(bench=bench, axes=axes, options=options, retries=retries, name=name)


def load_eval_sweep(path: str | Path) -> EvalSweep:
    """Read and validate a sweep file (:func:`parse_eval_sweep`)."""
    return parse_eval_sweep(read_yaml(path), str(path))
