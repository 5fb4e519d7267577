"""Sweeps that outgrow one process: the evaluation matrix on Ray.

``tirenet sweep eval CONFIG.yaml --out TABLE.parquet`` runs every cell of a matrix
(controllers x friction modes x roads x plants x seeds ...) described in one YAML file
(:mod:`tirenet.sweep.config`) as Ray tasks, each cell by the same per-episode code the
serial ``tirenet eval abs | esc | cmbs`` runs (:mod:`tirenet.sweep.cells`), and streams one
row per cell into one Parquet table (:mod:`tirenet.sweep.table`); the engine
(:mod:`tirenet.sweep.engine`) resumes a table, retries a failed cell and then records its
error. ``tirenet sweep train`` (the ``train`` package, :mod:`train.sweep`) runs training
seeds x configs and an optional Ray Tune search through the same Ray session helper.

Ray, pyarrow and PyYAML are the optional extra ``sweep`` (``pip install -e ".[sweep]"``);
they are imported only when a sweep runs, never by ``import tirenet`` or ``tirenet --help``.
"""

from __future__ import annotations

__all__ = ["config", "cells", "table", "engine"]
