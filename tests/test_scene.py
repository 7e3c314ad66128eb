"""Scene files and their geometry: every kind read and checked, the signed distance against
closed forms and against a second route (the nearest of many points sampled on the
surface), at two sizes each."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexantenna.params.scene import load_scene, scene_from_dict
from flexantenna.params.validate import ParameterError

DESK = """
name = "desk"
[[objects]]
kind = "cylinder"
center_m = [0.30, 0.12, 0.0]
axis = [0.0, 0.0, 2.0]
radius_m = 0.02
length_m = 0.4
stiffness_n_per_m = 1e6
friction_coefficient = 0.3
[[objects]]
kind = "sphere"
center_m = [0.25, -0.1, 0.05]
radius_m = 0.03
[[objects]]
kind = "box"
center_m = [0.4, 0.0, 0.0]
size_m = [0.1, 0.2, 0.3]
yaw_rad = 0.5
[[objects]]
kind = "plane"
point_m = [0.45, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
"""


def test_a_scene_file_is_read_with_every_kind(tmp_path: Path) -> None:
    path = tmp_path / "desk.toml"
    path.write_text(DESK)
    scene = load_scene(path)
    assert scene.name == "desk" and [o.kind for o in scene.objects] == [
        "cylinder", "sphere", "box", "plane"]  # fmt: skip
    cyl, sphere, box, plane = scene.objects
    np.testing.assert_allclose(cyl.direction, [0, 0, 1])  # the axis made a unit vector
    assert cyl.stiffness_n_per_m == 1e6 and cyl.friction_coefficient == 0.3
    assert sphere.stiffness_n_per_m is None and box.yaw_rad == 0.5
    np.testing.assert_allclose(plane.center_m, [0.45, 0, 0])


def _sphere_points(n: int) -> np.ndarray:
    """Nearly uniform unit vectors (a Fibonacci sphere)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = math.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _cylinder_surface(c: np.ndarray, radius: float, length: float, n: int) -> np.ndarray:
    """Points on a z-axis capped cylinder's surface: the side and both caps."""
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    z = np.linspace(-length / 2, length / 2, n)
    side = np.stack(
        [radius * np.cos(t)[:, None].repeat(n, 1), radius * np.sin(t)[:, None].repeat(n, 1),
         np.broadcast_to(z, (n, n))], axis=-1).reshape(-1, 3)  # fmt: skip
    rr = np.linspace(0, radius, n)
    disc = np.stack([rr[:, None] * np.cos(t), rr[:, None] * np.sin(t)], axis=-1).reshape(-1, 2)
    caps = [np.column_stack([disc, np.full(len(disc), h)]) for h in (-length / 2, length / 2)]
    return np.vstack([side, *caps]) + c


def _box_surface(c: np.ndarray, size: np.ndarray, yaw: float, n: int) -> np.ndarray:
    """Points on a yawed box's six faces."""
    u = np.linspace(-0.5, 0.5, n)
    a, b = np.meshgrid(u, u)
    faces = []
    for axis in range(3):
        for side in (-0.5, 0.5):
            f = np.zeros((n * n, 3))
            others = [i for i in range(3) if i != axis]
            f[:, others[0]], f[:, others[1]], f[:, axis] = a.ravel(), b.ravel(), side
            faces.append(f * size)
    local = np.vstack(faces)
    cs, sn = math.cos(yaw), math.sin(yaw)
    rot = np.array([[cs, -sn, 0], [sn, cs, 0], [0, 0, 1]])
    return local @ rot.T + c


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_the_signed_distance_is_the_surface_distance(scale: float) -> None:
    """Closed forms where there are (a sphere, a plane, a cylinder's side and cap, a box's
    face); and, for points outside, the distance to the nearest of many points sampled on
    the surface (the samples' spacing bounds the difference)."""
    c = np.array([0.3, 0.1, -0.05])
    scene = scene_from_dict({"objects": [
        {"kind": "sphere", "center_m": list(c), "radius_m": 0.03 * scale},
        {"kind": "plane", "point_m": list(c), "normal": [0.0, 3.0, 4.0]},
        {"kind": "cylinder", "center_m": list(c), "axis": [0, 0, 1], "radius_m": 0.02 * scale,
         "length_m": 0.1 * scale},
        {"kind": "box", "center_m": list(c), "size_m": [0.04 * scale, 0.06 * scale,
                                                        0.08 * scale], "yaw_rad": 0.7},
    ]}, source="test")  # fmt: skip
    sphere, plane, cyl, box = scene.objects
    rng = np.random.default_rng(3)
    pts = c + rng.normal(scale=0.08 * scale, size=(200, 3))
    np.testing.assert_allclose(
        sphere.signed_distance_m(pts), np.linalg.norm(pts - c, axis=1) - 0.03 * scale, atol=1e-12
    )
    np.testing.assert_allclose(plane.signed_distance_m(pts), (pts - c) @ [0, 0.6, 0.8], atol=1e-12)
    r, half = 0.02 * scale, 0.05 * scale
    side = c + np.array([2 * r, 0, 0.3 * half])  # beside the side, within the caps: r away
    cap = c + np.array([0.3 * r, 0, 2 * half])  # above the cap, within its disc: half away
    assert cyl.signed_distance_m(side) == pytest.approx(r)
    assert cyl.signed_distance_m(cap) == pytest.approx(half)
    assert cyl.signed_distance_m(c) == pytest.approx(-r)  # the centre: nearest the side
    # The second route, for points outside: the nearest sampled surface point.
    surfaces = {
        "cylinder": (cyl, _cylinder_surface(c, r, 2 * half, 120)),
        "box": (box, _box_surface(c, np.array([0.04, 0.06, 0.08]) * scale, 0.7, 120)),
        "sphere": (sphere, c + 0.03 * scale * _sphere_points(20000)),
    }
    for name, (obj, surface) in surfaces.items():
        d = obj.signed_distance_m(pts)
        out = pts[d > 0]
        nearest = np.min(np.linalg.norm(out[:, None, :] - surface[None, :, :], axis=2), axis=1)
        spacing = 0.1 * scale / 100  # about the samples' spacing on the largest face
        np.testing.assert_allclose(d[d > 0], nearest, atol=spacing, err_msg=name)
        assert np.all(nearest >= d[d > 0] - 1e-12), name  # a sample is never nearer


def test_the_normal_points_out_of_the_surface() -> None:
    scene = scene_from_dict({"objects": [
        {"kind": "sphere", "center_m": [0.2, 0, 0], "radius_m": 0.05},
        {"kind": "box", "center_m": [0.4, 0, 0], "size_m": [0.1, 0.1, 0.1],
         "yaw_rad": math.pi / 2},
    ]}, source="test")  # fmt: skip
    sphere, box = scene.objects
    p = np.array([0.2, 0.0, 0.0]) + 0.06 * np.array([0.6, 0.0, 0.8])
    np.testing.assert_allclose(sphere.normal(p), [0.6, 0, 0.8], atol=1e-6)
    np.testing.assert_allclose(box.normal([0.4, 0.0, 0.2]), [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(box.normal([0.4, 0.08, 0.0]), [0, 1, 0], atol=1e-6)
    assert scene.signed_distance_m([0.3, 0.0, 0.0]) == pytest.approx(0.05)  # between both


@pytest.mark.parametrize(
    ("objects", "message"),
    [
        ([{"kind": "cone", "center_m": [0, 0, 0]}], "kind='cone' must be one of"),
        ([{"kind": "sphere", "center_m": [0.2, 0, 0]}], "missing radius_m"),
        ([{"kind": "sphere", "center_m": [0.2, 0, 0], "radius_m": 0.1, "colour": 1}],
         "unknown key(s) 'colour'"),
        ([{"kind": "cylinder", "center_m": [0.2, 0, 0], "axis": [0, 0, 0], "radius_m": 0.01,
           "length_m": 0.1}], "has no direction"),
        ([{"kind": "sphere", "center_m": [0.2, 0, 0], "radius_m": -0.1}], "radius_m=-0.1"),
        ([{"kind": "sphere", "center_m": [0.2, float("nan"), 0], "radius_m": 0.1}],
         "center_m[1]=nan must be finite"),
        ([{"kind": "sphere", "center_m": [20.0, 0, 0], "radius_m": 0.1}], "beyond 10 m"),
        ([{"kind": "sphere", "center_m": [0.2, 0], "radius_m": 0.1}], "must be three numbers"),
        ([{"kind": "box", "center_m": [0.2, 0, 0], "size_m": [0.1, 0, 0.1]}],
         "three lengths > 0"),
        ([{"kind": "plane", "point_m": [0.2, 0, 0], "normal": [1, 0, 0],
           "friction_coefficient": -1}], "friction_coefficient=-1"),
        ([{"kind": "plane", "point_m": [0.2, 0, 0], "normal": [1, 0, 0],
           "stiffness_n_per_m": 0}], "stiffness_n_per_m=0"),
        ("none", "must be a list of tables"),
        ([5], "expected a table"),
    ],
)  # fmt: skip
def test_bad_objects_are_refused_naming_the_object_and_key(objects: object, message: str) -> None:
    with pytest.raises(ParameterError) as info:
        scene_from_dict({"name": "bad", "objects": objects}, source="bad.toml")
    assert message in str(info.value) and "bad.toml" in str(info.value)


def test_a_scene_file_with_unknown_keys_or_not_toml_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\nobject = []\n')
    with pytest.raises(ParameterError, match="unknown key"):
        load_scene(path)
    path.write_bytes(b"\x00\xff")
    with pytest.raises(ParameterError, match="not a TOML scene file"):
        load_scene(path)
    assert load_scene(_empty(tmp_path)).objects == ()


def _empty(tmp_path: Path) -> Path:
    path = tmp_path / "empty.toml"
    path.write_text('name = "nothing in reach"\n')
    return path
