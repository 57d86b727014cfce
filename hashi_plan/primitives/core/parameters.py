"""Named slices of one parameter vector: what a built problem takes anew at every solve.

A problem built once and solved many times (:class:`hashi_plan.planner.Planner`) keeps every
number that differs between two calls of the same structure out of its expressions: the
item's mass, friction and stiffness, where the contacts are, the limits and the weights. They
enter as one CasADi parameter vector, and a :class:`ParameterLayout` names its parts, so that
the rows read ``q["mu"]`` where they read a number before and the caller packs the numbers
by the same names. CasADi has no such named layout of its own (its ``struct`` tools went with
its Python 2 helpers), hence this small one.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from hashi_plan.errors import InputError


class ParameterLayout:
    """An ordered set of named parameter blocks, each a flat slice of one vector.

    Args:
        blocks: ``(name, size)`` pairs in vector order; a matrix block is stored flat,
            column-major (CasADi's order).
    """

    def __init__(self, blocks: Iterable[tuple[str, int]]) -> None:
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in blocks:
            if name in self.slices:
                raise ValueError(f"parameter {name!r} declared twice")
            self.slices[name] = slice(start, start + int(size))
            start += int(size)
        self.size = start

    def symbols(self, vector) -> dict:
        """The blocks of a symbolic ``(size, 1)`` vector by name (scalars as scalars)."""
        return {
            name: vector[s.start] if s.stop - s.start == 1 else vector[s]
            for name, s in self.slices.items()
        }

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        """One vector ``(size,)`` from a value per block (matrices flattened column-major).

        Raises:
            InputError: a block is missing, unknown, of the wrong size, or not finite.
        """
        missing = self.slices.keys() - values.keys()
        unknown = values.keys() - self.slices.keys()
        if missing or unknown:
            raise InputError(f"parameters missing {sorted(missing)} and unknown {sorted(unknown)}")
        vector = np.empty(self.size)
        for name, s in self.slices.items():
            flat = np.asarray(values[name], dtype=float).ravel(order="F")
            if flat.size != s.stop - s.start:
                raise InputError(
                    f"parameter {name!r} has {flat.size} values, the layout {s.stop - s.start}"
                )
            if not np.all(np.isfinite(flat)):
                raise InputError(f"parameter {name!r} is not finite: {flat.tolist()}")
            vector[s] = flat
        return vector


def check_weights(what: str, weights: Mapping[str, float], names: tuple[str, ...]) -> None:
    """Refuse objective weights that are not exactly ``names``, each finite and >= 0.

    Raises:
        InputError: naming ``what`` (``"roll"``, ``"flip"``), the names and what was given.
    """
    if sorted(weights) != sorted(names) or not all(
        np.isfinite(w) and w >= 0 for w in weights.values()
    ):
        raise InputError(
            f"{what} weights must be {names}, each finite and >= 0; got {dict(weights)!r}"
        )
