"""Food items: shape, mass, inertia, friction, stiffness and damage limit.

An item lives in its own frame: origin at the centre of mass, axes along the shape's axes, z up
when it rests on the support. ``dimensions`` are the full extents along the item's x, y, z [m]:

- ``box``: edge lengths; ``ellipsoid``: full axis lengths; ``sphere``: three equal diameters;
- ``cylinder`` and ``capsule``: the extent along ``axis`` is the total length (a capsule's
  includes its two hemispherical caps), the other two are equal diameters.

Files in ``scenarios/items/`` give each quantity as ``{ value, unit, source }`` (see
``robots/hashi.toml``); mass and dimensions come from the paper's grasping table, the contact
properties are assumptions with a one-line rationale each.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan._data import data_dir
from hashi_plan._toml import UNITS, quantity, read_toml
from hashi_plan.errors import ConfigError, InputError

SCHEMA = "hashi-item/1"
SHAPES = ("box", "cylinder", "capsule", "ellipsoid", "sphere")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Item:
    """A food item as the planner sees it: a rigid body with contact properties.

    Attributes:
        name: item name, e.g. ``"grape"``.
        shape: one of :data:`SHAPES`.
        dimensions: full extents along the item's x, y, z [m].
        mass: [kg].
        inertia: principal moments about the centre of mass along the item axes [kg m^2].
        friction: Coulomb friction coefficient against the silicone sock.
        support_friction: Coulomb friction coefficient against the support.
        torsional_friction: soft-finger torsional friction: the largest torque about the contact
            normal is ``torsional_friction * normal_force`` [m].
        contact_stiffness: normal stiffness of one sock contact [N/m].
        damage_force: largest squeeze (normal) force the item tolerates at one contact [N].
        axis: symmetry axis of a cylinder or capsule (``"x"``, ``"y"`` or ``"z"``).
        description: one line on what the item is.
        sources: provenance of every quantity by name.
    """

    name: str
    shape: str
    dimensions: tuple[float, float, float]
    mass: float
    inertia: tuple[float, float, float]
    friction: float
    support_friction: float
    torsional_friction: float
    contact_stiffness: float
    damage_force: float
    axis: str = "z"
    description: str = ""
    sources: MappingProxyType[str, str] = field(default_factory=lambda: MappingProxyType({}))

    def __reduce__(self):
        # a MappingProxyType does not pickle: an item travels (to a batch's workers) with its
        # sources as a dict
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return (_unpickle_item, (values | {"sources": dict(self.sources)},))

    @property
    def half_extents(self) -> NDArray[np.float64]:
        """Half the dimensions [m]."""
        return 0.5 * np.asarray(self.dimensions)

    def surface_point(
        self, direction: ArrayLike, origin: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Where the ray from ``origin`` (inside; the centre by default) along ``direction``
        leaves the item, and the outward unit normal there (item frame) [m].

        The exit is found by bisection on :meth:`contains` (to round-off), the normal from the
        shape's implicit surface at that point.

        Raises:
            InputError: a zero or non-finite direction, or an origin outside the item.
        """
        d = np.asarray(direction, dtype=float)
        norm = np.linalg.norm(d)
        if d.shape != (3,) or not np.isfinite(norm) or norm == 0.0:
            raise InputError(f"direction must be a non-zero 3-vector, got {direction!r}")
        d = d / norm
        start = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
        if not self.contains(start):
            raise InputError(f"ray origin {start.tolist()} is outside the item {self.name!r}")
        inside, outside = 0.0, float(np.linalg.norm(self.dimensions) + np.linalg.norm(start))
        for _ in range(200):
            middle = 0.5 * (inside + outside)
            if middle in (inside, outside):
                break
            if self.contains(start + middle * d):
                inside = middle
            else:
                outside = middle
        point = start + inside * d
        return point, self.normal_at(point)

    def normal_at(self, point: ArrayLike) -> NDArray[np.float64]:
        """Outward unit normal of the surface at ``point`` (item frame)."""
        p = np.asarray(point, dtype=float)
        h = self.half_extents
        if self.shape == "box":
            face = int(np.argmax(np.abs(p) / h))
            normal = np.zeros(3)
            normal[face] = 1.0 if p[face] >= 0 else -1.0
            return normal
        if self.shape in ("ellipsoid", "sphere"):
            normal = p / h**2
            return normal / np.linalg.norm(normal)
        k = AXES.index(self.axis)
        radial = [i for i in range(3) if i != k]
        radius = h[radial[0]]
        if self.shape == "cylinder":
            normal = np.zeros(3)
            rho = np.hypot(p[radial[0]], p[radial[1]])
            if abs(p[k]) / h[k] >= rho / radius:
                normal[k] = 1.0 if p[k] >= 0 else -1.0
            else:
                normal[radial] = p[radial] / rho
            return normal
        half_body = h[k] - radius
        centre = np.zeros(3)
        centre[k] = np.clip(p[k], -half_body, half_body)
        normal = p - centre
        return normal / np.linalg.norm(normal)

    def support(self, direction: ArrayLike) -> float:
        """Support function: the largest ``direction . p`` over the item's points ``p`` [m]
        (item frame, from the centre), for a unit ``direction``."""
        w = np.asarray(direction, dtype=float)
        w = w / np.linalg.norm(w)
        h = self.half_extents
        if self.shape == "box":
            return float(np.sum(h * np.abs(w)))
        if self.shape in ("ellipsoid", "sphere"):
            return float(np.sqrt(np.sum((h * w) ** 2)))
        k = AXES.index(self.axis)
        radius = h[(k + 1) % 3]
        half_body = h[k] - (radius if self.shape == "capsule" else 0.0)
        across = np.sqrt(max(0.0, 1.0 - w[k] ** 2))
        if self.shape == "cylinder":
            return float(half_body * abs(w[k]) + radius * across)
        return float(half_body * abs(w[k]) + radius)

    def distance(self, point: ArrayLike) -> float:
        """Signed distance [m] of an item-frame ``point`` from the surface: positive outside,
        negative inside (see :func:`signed_distance`)."""
        return signed_distance(self.shape, self.half_extents, self.axis, point)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether item-frame points ``(..., 3)`` [m] lie inside the item (surface counts)."""
        p = np.asarray(points, dtype=float)
        h = self.half_extents
        if self.shape == "box":
            return np.all(np.abs(p) <= h, axis=-1)
        if self.shape in ("ellipsoid", "sphere"):
            return np.sum((p / h) ** 2, axis=-1) <= 1.0
        k = AXES.index(self.axis)
        radial = [i for i in range(3) if i != k]
        radius = h[radial[0]]
        r2 = p[..., radial[0]] ** 2 + p[..., radial[1]] ** 2
        if self.shape == "cylinder":
            return (r2 <= radius**2) & (np.abs(p[..., k]) <= h[k])
        half_body = h[k] - radius
        along = np.clip(p[..., k], -half_body, half_body)
        return r2 + (p[..., k] - along) ** 2 <= radius**2


def _unpickle_item(values: dict[str, Any]) -> Item:
    return Item(**(values | {"sources": MappingProxyType(values["sources"])}))


def signed_distance(shape: str, half_extents: ArrayLike, axis: str, point: ArrayLike):
    """Signed distance [m] of item-frame points ``(..., 3)`` from the surface of an item of
    ``shape`` (one of :data:`SHAPES`), ``half_extents`` [m] and symmetry ``axis``: positive
    outside, negative inside, exact for every shape; a float for one point, else ``(...)``.

    A box or a cylinder: from the excess ``e`` of the point's coordinates over the half
    extents (the cylinder's radially and along its axis), ``|max(e, 0)| + min(max e, 0)``; a
    capsule: the distance to its axis segment less its radius; an ellipsoid: ``|p - q|`` to
    the nearest surface point ``q = h^2 p / (t + h^2)``, ``t > -min h^2`` the root of
    ``sum (h p / (t + h^2))^2 = 1``. The left side falls strictly with ``t`` there, so the
    root is bracketed and bisected, every point at once, to the bracket's round-off (NumPy
    and SciPy have no vectorised bracketing root finder; SciPy's ``brentq`` takes one at a
    time). A point on the plane of the smallest half axis is moved 1e-12 m off it, where that
    root may not give the nearest point.
    """
    p = np.array(point, dtype=float)
    h = np.asarray(half_extents, dtype=float)
    if shape == "sphere":
        distance = np.linalg.norm(p, axis=-1) - h[0]
    elif shape == "ellipsoid":
        distance = _ellipsoid_distance(p, h)
    elif shape == "box":
        distance = _excess_distance(np.abs(p) - h)
    else:
        k = AXES.index(axis)
        radius = float(h[(k + 1) % 3])
        radial = np.hypot(*np.delete(p, k, axis=-1).T).T
        if shape == "capsule":
            half_body = h[k] - radius
            beyond = np.abs(p[..., k]) - np.minimum(np.abs(p[..., k]), half_body)
            distance = np.hypot(radial, beyond) - radius
        else:
            excess = np.stack([radial - radius, np.abs(p[..., k]) - h[k]], axis=-1)
            distance = _excess_distance(excess)
    return float(distance) if np.ndim(distance) == 0 else distance


def _excess_distance(excess: np.ndarray) -> np.ndarray:
    """A box's (or a cylinder's) signed distance from the excess over its half extents."""
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
    return outside + np.minimum(np.max(excess, axis=-1), 0.0)


def _ellipsoid_distance(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    """An ellipsoid's signed distance of points ``(..., 3)`` (see :func:`signed_distance`)."""
    smallest = int(np.argmin(h))
    off_plane = p[..., smallest]
    p[..., smallest] = np.where(np.abs(off_plane) < 1e-12, 1e-12, off_plane)
    h2 = h * h
    low = np.full(p.shape[:-1], -h2[smallest] * (1.0 - 1e-15))
    high = np.maximum(0.0, np.linalg.norm(p, axis=-1) * np.max(h))
    # 200 halvings reach the bracket's round-off from any start (2^-200 of ~1e-2 m^2)
    for _ in range(200):
        middle = 0.5 * (low + high)
        if np.all((middle == low) | (middle == high)):  # no float left between them
            break
        above = np.sum((h * p / (middle[..., None] + h2)) ** 2, axis=-1) > 1.0
        low, high = np.where(above, middle, low), np.where(above, high, middle)
    t = 0.5 * (low + high)
    gap = np.linalg.norm(p - h2 * p / (t[..., None] + h2), axis=-1)
    return np.where(np.sum((p / h) ** 2, axis=-1) >= 1.0, gap, -gap)


def uniform_inertia(
    shape: str, dimensions: tuple[float, float, float], mass: float, axis: str = "z"
) -> tuple[float, float, float]:
    """Principal moments of a uniform solid about its centre of mass [kg m^2]."""
    a, b, c = (0.5 * x for x in dimensions)
    if shape == "box":
        dx, dy, dz = dimensions
        return (
            mass * (dy**2 + dz**2) / 12,
            mass * (dx**2 + dz**2) / 12,
            mass * (dx**2 + dy**2) / 12,
        )
    if shape in ("ellipsoid", "sphere"):
        return (mass * (b**2 + c**2) / 5, mass * (a**2 + c**2) / 5, mass * (a**2 + b**2) / 5)
    k = AXES.index(axis)
    radius = 0.5 * dimensions[(k + 1) % 3]
    length = dimensions[k]
    if shape == "cylinder":
        along, across = mass * radius**2 / 2, mass * (3 * radius**2 + length**2) / 12
    else:  # capsule: a cylinder of length h plus two hemispheres, one density
        h = length - 2 * radius
        v_cyl, v_hemi = math.pi * radius**2 * h, 2.0 / 3.0 * math.pi * radius**3
        m_cyl = mass * v_cyl / (v_cyl + 2 * v_hemi)
        m_hemi = mass * v_hemi / (v_cyl + 2 * v_hemi)
        along = m_cyl * radius**2 / 2 + 2 * (2.0 / 5.0) * m_hemi * radius**2
        hemi_own = 83.0 / 320.0 * m_hemi * radius**2  # about its centroid, perpendicular axis
        offset = h / 2 + 3.0 * radius / 8.0  # hemisphere centroid from the capsule centre
        across = m_cyl * (3 * radius**2 + h**2) / 12 + 2 * (hemi_own + m_hemi * offset**2)
    moments = [across, across, across]
    moments[k] = along
    return (moments[0], moments[1], moments[2])


def items_dir() -> Path:
    """The shipped item folder, ``scenarios/items/``."""
    return data_dir("scenarios") / "items"


def available_items(directory: str | Path | None = None) -> tuple[str, ...]:
    """Names of the item files in a folder (the shipped ``scenarios/items/`` by default)."""
    folder = Path(directory) if directory is not None else items_dir()
    return tuple(sorted(p.stem for p in folder.glob("*.toml")))


def load_item(name_or_path: str | Path, directory: str | Path | None = None) -> Item:
    """Load an item by name (from ``scenarios/items/``) or from a TOML file path.

    Raises:
        ConfigError: unknown item (the message lists the valid names) or a malformed file.
    """
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" and candidate.is_file():
        path = candidate
    else:
        folder = Path(directory) if directory is not None else items_dir()
        path = folder / f"{name_or_path}.toml"
        if not path.is_file():
            raise ConfigError(
                f"unknown item {str(name_or_path)!r}; valid items: {list(available_items(folder))}"
            )
    doc = read_toml(path, "item")
    return _item_from_doc(path, doc)


def item_from_doc(doc: dict[str, Any], where: str) -> Item:
    """An item from a parsed document of the item file's form, e.g. one line of a batch of
    requests (:mod:`hashi_plan.batch`): the same keys and ``{ value, unit }`` quantities, their
    ``source`` and the ``schema`` optional; or ``{"base": NAME, ...}``, the shipped (or file)
    item ``NAME`` with the quantities given replaced.

    Args:
        doc: the document.
        where: where it comes from, for messages (``"requests.jsonl line 3"``).

    Raises:
        ConfigError: an unknown base item, key or unit, a malformed quantity or shape.
    """
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: an item must be a name or a table, got {doc!r}")
    doc = dict(doc)
    if "base" in doc:
        base = doc.pop("base")
        if not isinstance(base, str):
            raise ConfigError(f"{where}: item base must name an item, got {base!r}")
        path = Path(base) if base.endswith(".toml") else items_dir() / f"{base}.toml"
        if not path.is_file():
            raise ConfigError(f"{where}: unknown item {base!r}; valid items: {available_items()}")
        base_doc = read_toml(path, "item")
        unknown = sorted(set(doc) - set(base_doc) - {"name", "description"})
        if unknown:
            raise ConfigError(f"{where}: unknown item keys {unknown}")
        doc = {**base_doc, **doc}
    doc.setdefault("schema", SCHEMA)
    doc.setdefault("name", "item")
    return _item_from_doc(Path(where), doc, sources=False)


def _item_from_doc(path: Path, doc: dict[str, Any], *, sources: bool = True) -> Item:
    if doc.get("schema") != SCHEMA:
        raise ConfigError(f"{path}: schema is {doc.get('schema')!r}, expected {SCHEMA!r}")
    shape = doc.get("shape")
    if shape not in SHAPES:
        raise ConfigError(f"{path}: shape {shape!r}; valid shapes: {SHAPES}")
    axis = doc.get("axis", "z")
    if axis not in AXES:
        raise ConfigError(f"{path}: axis {axis!r}; valid axes: {AXES}")
    values, provenance = {}, {}
    for key in (
        "mass",
        "friction",
        "support_friction",
        "torsional_friction",
        "contact_stiffness",
        "damage_force",
    ):
        values[key], provenance[key] = quantity(path, key, doc.get(key), source=sources)
        if not values[key] > 0.0:
            raise ConfigError(f"{path}: {key} must be positive, got {values[key]}")
    dims_entry = doc.get("dimensions")
    values_ok = isinstance(dims_entry, dict) and isinstance(dims_entry.get("value"), list)
    if (
        not values_ok
        or len(dims_entry["value"]) != 3
        or not all(_finite(v) for v in dims_entry["value"])
    ):
        raise ConfigError(f"{path}: dimensions must be {{ value = [x, y, z], unit, source }}")
    factor = UNITS.get(dims_entry.get("unit", ""))
    if factor is None:
        raise ConfigError(
            f"{path}: dimensions unit {dims_entry.get('unit')!r}; valid: {sorted(UNITS)}"
        )
    dims = tuple(float(v) * factor for v in dims_entry["value"])
    provenance["dimensions"] = str(dims_entry.get("source", ""))
    if not all(d > 0.0 for d in dims):
        raise ConfigError(f"{path}: dimensions must be positive, got {dims}")
    _check_shape(path, shape, dims, axis)
    inertia = uniform_inertia(shape, dims, values["mass"], axis)  # type: ignore[arg-type]
    return Item(
        name=str(doc.get("name", path.stem)),
        shape=shape,
        dimensions=dims,  # type: ignore[arg-type]
        mass=values["mass"],
        inertia=inertia,
        friction=values["friction"],
        support_friction=values["support_friction"],
        torsional_friction=values["torsional_friction"],
        contact_stiffness=values["contact_stiffness"],
        damage_force=values["damage_force"],
        axis=axis,
        description=str(doc.get("description", "")),
        sources=MappingProxyType(provenance),
    )


def _finite(value: Any) -> bool:
    number = isinstance(value, int | float) and not isinstance(value, bool)
    return number and math.isfinite(value)


def _check_shape(path: Path, shape: str, dims: tuple[float, ...], axis: str) -> None:
    if shape == "sphere" and not (
        math.isclose(dims[0], dims[1]) and math.isclose(dims[1], dims[2])
    ):
        raise ConfigError(f"{path}: a sphere needs three equal dimensions, got {dims}")
    if shape in ("cylinder", "capsule"):
        k = AXES.index(axis)
        across = [dims[i] for i in range(3) if i != k]
        if not math.isclose(across[0], across[1]):
            raise ConfigError(
                f"{path}: a {shape} needs equal diameters across its {axis} axis, got {dims}"
            )
        if shape == "capsule" and dims[k] < across[0]:
            raise ConfigError(
                f"{path}: a capsule's length must be at least its diameter, got {dims}"
            )
