"""Scenes: objects in the robot's base frame, read from a TOML scene file, and their
geometry (the distance of a point to each surface, and its outward normal).

The base frame (metres): ``x`` along the rod at rest, ``z`` up; the azimuth turns about
``z``, the elevation about the azimuth-turned ``y`` axis.  A scene file::

    name = "desk"
    [[objects]]
    kind = "cylinder"          # also "sphere", "box", "plane"
    center_m = [0.30, 0.12, 0.0]
    axis = [0.0, 0.0, 1.0]     # cylinders: the axis; boxes: size_m, yaw_rad; planes: normal
    radius_m = 0.02
    length_m = 0.4
    stiffness_n_per_m = 1e6    # optional; friction_coefficient optional

A point's signed distance is positive outside the object and negative inside; a box is
yawed about ``z``, a cylinder is capped, a plane is the half-space behind its normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from .toml_io import read_toml
from .validate import ParameterError, finite, nonnegative, positive

__all__ = [
    "OBJECT_KINDS",
    "REACH_M",
    "ObjectKind",
    "Scene",
    "SceneObject",
    "load_scene",
    "scene_from_dict",
]

FloatArray = NDArray[np.float64]

ObjectKind = Literal["cylinder", "sphere", "box", "plane"]
OBJECT_KINDS: tuple[ObjectKind, ...] = get_args(ObjectKind)

REACH_M = 10.0
"""No object's centre (or a plane's point) may lie farther than 10 m from the base: a
scene is the space a rod of at most 10 m can reach (the rod's own length limit)."""

_KEYS: dict[str, tuple[set[str], set[str]]] = {  # kind: (required, optional) keys
    "cylinder": ({"center_m", "axis", "radius_m", "length_m"}, set()),
    "sphere": ({"center_m", "radius_m"}, set()),
    "box": ({"center_m", "size_m"}, {"yaw_rad"}),
    "plane": ({"point_m", "normal"}, set()),
}
_COMMON = {"kind", "stiffness_n_per_m", "friction_coefficient"}


def _vector(owner: str, name: str, value: Any, *, unit: bool = False) -> FloatArray:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ParameterError(f"{owner}: {name}={value!r} must be three numbers")
    v = np.array([finite(owner, f"{name}[{i}]", x) for i, x in enumerate(value)])
    if unit:
        norm = float(np.linalg.norm(v))
        if not norm > 1e-9:
            raise ParameterError(f"{owner}: {name}={value!r} has no direction (zero length)")
        v = v / norm
    return v


@dataclass(frozen=True, eq=False)
class SceneObject:
    """One object of a scene (SI units, the base frame).

    Attributes
    ----------
    kind : {"cylinder", "sphere", "box", "plane"}
        Its shape.
    center_m : ndarray, shape (3,)
        Its centre (a plane: a point on it).
    direction : ndarray, shape (3,)
        A cylinder's axis, a plane's outward normal (unit); unused otherwise.
    radius_m : float
        A cylinder's or sphere's radius.
    length_m : float
        A cylinder's length along its axis.
    size_m : ndarray, shape (3,)
        A box's edge lengths along its own x, y, z.
    yaw_rad : float
        A box's turn about ``z``.
    stiffness_n_per_m : float or None
        Its contact stiffness (None: the twin's default).
    friction_coefficient : float
        Coulomb friction against the rod.
    """

    kind: ObjectKind
    center_m: FloatArray
    direction: FloatArray
    radius_m: float = 0.0
    length_m: float = 0.0
    size_m: FloatArray | None = None
    yaw_rad: float = 0.0
    stiffness_n_per_m: float | None = None
    friction_coefficient: float = 0.0

    def signed_distance_m(self, points_m: Any) -> FloatArray:
        """The signed distance of points to the surface (m; > 0 outside).

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            The points (base frame, m).
        """
        p = np.asarray(points_m, dtype=float) - self.center_m
        if self.kind == "sphere":
            return np.asarray(np.linalg.norm(p, axis=-1) - self.radius_m, dtype=float)
        if self.kind == "plane":
            return p @ self.direction
        if self.kind == "cylinder":
            along = p @ self.direction
            radial = np.linalg.norm(p - along[..., None] * self.direction, axis=-1)
            return _box_like(np.stack([radial - self.radius_m,
                                       np.abs(along) - self.length_m / 2], axis=-1))  # fmt: skip
        assert self.size_m is not None
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        local = np.stack([c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1],
                          p[..., 2]], axis=-1)  # fmt: skip
        return _box_like(np.abs(local) - self.size_m / 2)

    def normal(self, point_m: Any, *, step_m: float = 1e-6) -> FloatArray:
        """The outward unit normal at (or nearest to) a point: the distance's gradient.

        Parameters
        ----------
        point_m : array_like, shape (3,)
            The point (m).
        step_m : float
            The central difference's step (m).
        """
        p = np.asarray(point_m, dtype=float)
        steps = np.eye(3) * step_m
        g = (self.signed_distance_m(p + steps) - self.signed_distance_m(p - steps)) / (2 * step_m)
        return g / float(np.linalg.norm(g))


def _box_like(q: FloatArray) -> FloatArray:
    """The exact signed distance of a box from its per-axis excesses ``|x| - half``."""
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return np.asarray(outside + inside, dtype=float)


@dataclass(frozen=True)
class Scene:
    """Objects in the robot's base frame.

    Attributes
    ----------
    name : str
        What the scene is.
    objects : tuple of SceneObject
        Its objects.
    """

    name: str
    objects: tuple[SceneObject, ...]

    def signed_distance_m(self, points_m: Any) -> FloatArray:
        """The distance of points to the nearest surface of any object (m; > 0 outside all).

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            The points (m).
        """
        if not self.objects:
            return np.full(np.shape(points_m)[:-1], math.inf)
        return np.asarray(
            np.min([o.signed_distance_m(points_m) for o in self.objects], axis=0), dtype=float
        )


def _object(data: Any, owner: str) -> SceneObject:
    if not isinstance(data, dict):
        raise ParameterError(f"{owner}: expected a table, got {data!r}")
    kind = data.get("kind")
    if kind not in OBJECT_KINDS:
        raise ParameterError(f"{owner}: kind={kind!r} must be one of {', '.join(OBJECT_KINDS)}")
    required, optional = _KEYS[kind]
    missing = sorted(required - set(data))
    unknown = sorted(set(data) - required - optional - _COMMON)
    if missing or unknown:
        what = [f"missing {', '.join(missing)}"] if missing else []
        what += [f"unknown key(s) {', '.join(map(repr, unknown))}"] if unknown else []
        keys = ", ".join(sorted(required | optional | _COMMON))
        raise ParameterError(f"{owner}: a {kind}: {'; '.join(what)} (its keys: {keys})")
    where = "point_m" if kind == "plane" else "center_m"
    center = _vector(owner, where, data[where])
    if not float(np.linalg.norm(center)) <= REACH_M:
        raise ParameterError(f"{owner}: {where}={data[where]!r} lies beyond {REACH_M:g} m")
    direction = np.zeros(3)
    if kind in ("cylinder", "plane"):
        name = "axis" if kind == "cylinder" else "normal"
        direction = _vector(owner, name, data[name], unit=True)
    fields: dict[str, Any] = {}
    for name in ("radius_m", "length_m"):
        if name in required:
            positive(owner, name, data[name])
            fields[name] = float(data[name])
    if kind == "box":
        size = _vector(owner, "size_m", data["size_m"])
        if not np.all(size > 0):
            raise ParameterError(f"{owner}: size_m={data['size_m']!r} must be three lengths > 0")
        fields["size_m"] = size
        fields["yaw_rad"] = finite(owner, "yaw_rad", data.get("yaw_rad", 0.0))
    for name, hi in (("radius_m", REACH_M), ("length_m", 2 * REACH_M)):
        if name in fields and not fields[name] <= hi:
            raise ParameterError(f"{owner}: {name}={fields[name]!r} must be at most {hi:g} m")
    stiffness = data.get("stiffness_n_per_m")
    if stiffness is not None:
        positive(owner, "stiffness_n_per_m", stiffness)
        stiffness = float(stiffness)
    friction = data.get("friction_coefficient", 0.0)
    nonnegative(owner, "friction_coefficient", friction)
    if not float(friction) <= 10.0:
        raise ParameterError(f"{owner}: friction_coefficient={friction!r} must be at most 10")
    return SceneObject(kind, center, direction, stiffness_n_per_m=stiffness,
                       friction_coefficient=float(friction), **fields)  # fmt: skip


def scene_from_dict(data: Any, *, source: str) -> Scene:
    """A scene from its table (as read from TOML), every object checked.

    Parameters
    ----------
    data : Any
        The table: ``name`` and ``[[objects]]``.
    source : str
        Where it came from (for the messages).
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: expected a table, got {data!r}")
    unknown = sorted(set(data) - {"name", "objects"})
    if unknown:
        raise ParameterError(
            f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; known keys: name, objects"
        )
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ParameterError(f"{source}: name={name!r} must be a non-empty string")
    objects = data.get("objects", [])
    if not isinstance(objects, list):
        raise ParameterError(f"{source}: objects must be a list of tables ([[objects]])")
    made = tuple(_object(o, f"{source}: objects[{i}]") for i, o in enumerate(objects))
    return Scene(name, made)


def load_scene(path: str | Path) -> Scene:
    """Read a scene file (TOML, module docstring).

    Parameters
    ----------
    path : str or Path
        The file.
    """
    return scene_from_dict(read_toml(path, "scene"), source=str(path))
