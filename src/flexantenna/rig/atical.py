"""ATI calibration files (``.cal``): the matrix from gauge volts to force and torque.

A ``.cal`` file is XML: an ``FTSensor`` root (``Serial``, ``BodyStyle``, ``Family``,
``NumGages``) holding one or more ``Calibration`` elements (``ForceUnits``,
``TorqueUnits``, ``DistUnits``, optional ``AngleUnits``, default degrees).  Each carries
six ``Axis`` rows (``Name``, ``values``: one coefficient per gauge, ``scale``, ``max``) and a
``BasicTransform`` (``Dx Dy Dz`` in ``DistUnits``, ``Rx Ry Rz`` in ``AngleUnits``), and
usually six ``UserAxis`` rows.

Applied as ATI's DAQ F/T library applies them: the basic matrix is each ``Axis`` row divided
by its ``scale``; the tool transform of ``BasicTransform`` moves the reference point by ``d``
and rotates by ``R``: ``F' = R F``, ``T' = R (T + F x d)``, with ``R = (Rx Ry Rz)^T`` of the
three angles; the working matrix is the transform times the basic matrix.  ``UserAxis`` rows
are that working matrix already; a file with only them is read from them, and a file with
both is checked (they must agree).  Here the matrix is returned in SI (volts -> N, N m);
readings are ``M (v - v_bias)`` with the bias voltages taken at rest.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError
from .netft import FORCE_UNITS_N, TORQUE_UNITS_NM

__all__ = ["AXIS_NAMES", "CalibrationError", "SensorCalibration", "read_calibration"]

AXIS_NAMES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
DIST_UNITS_M = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}
ANGLE_UNITS_RAD = {"degrees": math.pi / 180, "deg": math.pi / 180, "degree": math.pi / 180,
                   "rad": 1.0, "radians": 1.0, "radian": 1.0}  # fmt: skip
AGREEMENT = 1e-3
"""``UserAxis`` rows must match the transformed ``Axis`` rows to this fraction of the
largest coefficient of their row (the files print five or six digits)."""


class CalibrationError(UserError):
    """The calibration file cannot be used; the message names the file and the element."""


@dataclass(frozen=True)
class SensorCalibration:
    """What a ``.cal`` file says, with the matrix in SI.

    Attributes
    ----------
    path : str
        The file.
    serial, body_style, family, part_number, cal_date : str
        As in the file.
    force_units, torque_units, dist_units : str
        The file's units.
    matrix_si : ndarray, shape (6, n_gauges)
        Gauge volts to Fx, Fy, Fz (N) and Tx, Ty, Tz (N m).
    max_load_si : ndarray, shape (6,)
        The rated loads (N, N m).
    source : str
        Which rows gave the matrix: "Axis" (with the BasicTransform) or "UserAxis".
    """

    path: str
    serial: str
    body_style: str
    family: str
    part_number: str
    cal_date: str
    force_units: str
    torque_units: str
    dist_units: str
    matrix_si: NDArray[np.float64]
    max_load_si: NDArray[np.float64]
    source: str

    @property
    def n_gauges(self) -> int:
        """Number of strain gauges (columns of the matrix)."""
        return int(self.matrix_si.shape[1])

    def convert(
        self, volts: NDArray[np.float64], bias_volts: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """F/T (N, N m) from gauge volts, less the bias taken at rest.

        Parameters
        ----------
        volts : ndarray
            The gauge voltages (V).
        bias_volts : ndarray
            The same at rest, unloaded (V).
        """
        delta = np.asarray(volts, dtype=np.float64) - np.asarray(bias_volts, dtype=np.float64)
        out: NDArray[np.float64] = self.matrix_si @ delta
        return out

    def to_json(self) -> dict[str, Any]:
        """What was read, for ``flexantenna hardware calibration --json``."""
        return {
            "path": self.path,
            "serial": self.serial,
            "body_style": self.body_style,
            "family": self.family,
            "part_number": self.part_number,
            "cal_date": self.cal_date,
            "force_units": self.force_units,
            "torque_units": self.torque_units,
            "dist_units": self.dist_units,
            "n_gauges": self.n_gauges,
            "source": self.source,
            "matrix_si": self.matrix_si.tolist(),
            "matrix_units": "rows Fx Fy Fz in N/V, Tx Ty Tz in N m/V",
            "max_load_si": self.max_load_si.tolist(),
        }


MAX_CONDITION = 1e8
"""The largest condition number a calibration matrix may have."""
GAUGE_FULL_SCALE_V = 10.0
"""The DAQ's full scale on a gauge (V)."""
MAX_OVERLOAD = 1e3
"""How far beyond its rated load a full-scale gauge reading may map (ATI's own matrices
give a few times)."""


def _rotation(rx: float, ry: float, rz: float) -> NDArray[np.float64]:
    """``(Rx Ry Rz)^T`` of the right-handed rotations about x, y and z."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))  # fmt: skip
    about_x = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    about_y = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    about_z = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    rotation: NDArray[np.float64] = (about_x @ about_y @ about_z).T
    return rotation


def tool_transform_si(
    d_m: NDArray[np.float64], angles_rad: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The 6 x 6 matrix of ``F' = R F``, ``T' = R (T + F x d)`` (SI)."""
    R = _rotation(*(float(a) for a in angles_rad))
    d = np.asarray(d_m, float)
    cross_d = np.array([[0.0, d[2], -d[1]], [-d[2], 0.0, d[0]], [d[1], -d[0], 0.0]])  # F x d
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[3:, :3] = R @ cross_d
    return out


def _attr(el: ET.Element, name: str, where: str, default: str | None = None) -> str:
    value = el.get(name, default)
    if value is None:
        raise CalibrationError(f"{where}: no {name} attribute")
    return value


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CalibrationError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise CalibrationError(f"{where}: {text!r} is not finite")
    return value


def _rows(
    cal: ET.Element, tag: str, n_gauges: int, where: str, *, scaled: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    elements = cal.findall(tag)
    if not elements:
        return None
    by_name = {}
    for el in elements:
        name = _attr(el, "Name", f"{where}: <{tag}>")
        w = f"{where}: <{tag} Name={name!r}>"
        values = [_number(v, f"{w} values") for v in _attr(el, "values", w).split()]
        if len(values) != n_gauges:
            raise CalibrationError(f"{w}: {len(values)} values for NumGages={n_gauges}")
        scale = _number(_attr(el, "scale", w, "1"), f"{w} scale") if scaled else 1.0
        if scale == 0:
            raise CalibrationError(f"{w}: scale is 0")
        by_name[name] = (np.asarray(values) / scale, _number(_attr(el, "max", w, "0"), w))
    missing = [n for n in AXIS_NAMES if n not in by_name]
    if missing:
        raise CalibrationError(f"{where}: no <{tag}> row for {', '.join(missing)}")
    return (
        np.array([by_name[n][0] for n in AXIS_NAMES]),
        np.array([by_name[n][1] for n in AXIS_NAMES]),
    )


def _check_matrix(
    matrix: NDArray[np.float64], max_load_si: NDArray[np.float64], where: str
) -> None:
    """Refuse a matrix no sensor has: one that does not give all six loads from the
    gauges (rank below six, or so ill-conditioned that round-off decides them), or one
    that turns a gauge's full-scale voltage into loads far beyond the rated ones."""
    singular = np.linalg.svd(matrix, compute_uv=False)
    if singular.size < 6 or not singular[-1] > MAX_CONDITION**-1 * singular[0]:
        cond = singular[0] / singular[-1] if singular[-1] > 0 else math.inf
        raise CalibrationError(
            f"{where}: the calibration matrix is singular or nearly so (condition number "
            f"{cond:.3g}, more than {MAX_CONDITION:g}): it cannot give the six loads"
        )
    rated = float(np.max(np.abs(max_load_si))) if max_load_si.size else 0.0
    full_scale = float(np.max(np.abs(matrix).sum(axis=1))) * GAUGE_FULL_SCALE_V
    if rated > 0 and not full_scale <= MAX_OVERLOAD * rated:
        raise CalibrationError(
            f"{where}: the calibration matrix turns {GAUGE_FULL_SCALE_V:g} V on the gauges "
            f"into {full_scale:.3g} (N or N m), over {MAX_OVERLOAD:g} times the rated load "
            f"({rated:.3g}): not a calibration of this sensor"
        )


def read_calibration(path: str | Path, index: int = 1) -> SensorCalibration:
    """Read calibration ``index`` (from 1) of an ATI ``.cal`` file.

    Parameters
    ----------
    path : str or Path
        The file.
    index : int
        Which ``Calibration`` element (files of multi-calibration sensors carry several).
    """
    where = str(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise CalibrationError(f"{where}: cannot read ({exc.strerror or exc})") from None
    except ET.ParseError as exc:
        raise CalibrationError(f"{where}: not an ATI calibration file (XML: {exc})") from None
    if root.tag != "FTSensor":
        raise CalibrationError(f"{where}: root element <{root.tag}>, not <FTSensor>")
    gauges_text = _attr(root, "NumGages", f"{where}: <FTSensor>")
    if not gauges_text.isdigit() or not 1 <= int(gauges_text) <= 8:
        raise CalibrationError(f"{where}: NumGages={gauges_text!r} must be 1-8")
    n_gauges = int(gauges_text)
    cals = root.findall("Calibration")
    if not 1 <= index <= len(cals):
        raise CalibrationError(f"{where}: no calibration {index} (the file has {len(cals)})")
    cal = cals[index - 1]
    here = f"{where}: <Calibration {index}>"
    fu, tu = _attr(cal, "ForceUnits", here), _attr(cal, "TorqueUnits", here)
    du, au = _attr(cal, "DistUnits", here, "m"), _attr(cal, "AngleUnits", here, "degrees")
    for value, table, key in (
        (fu, FORCE_UNITS_N, "ForceUnits"),
        (tu, TORQUE_UNITS_NM, "TorqueUnits"),
        (du, DIST_UNITS_M, "DistUnits"),
        (au, ANGLE_UNITS_RAD, "AngleUnits"),
    ):
        if value not in table:
            raise CalibrationError(f"{here}: {key}={value!r} unknown (one of {', '.join(table)})")
    to_si = np.array([FORCE_UNITS_N[fu]] * 3 + [TORQUE_UNITS_NM[tu]] * 3)[:, None]
    basic = _rows(cal, "Axis", n_gauges, here, scaled=True)
    user = _rows(cal, "UserAxis", n_gauges, here, scaled=False)
    if basic is None and user is None:
        raise CalibrationError(f"{here}: neither <Axis> nor <UserAxis> rows")
    if basic is not None:
        bt = cal.find("BasicTransform")
        tt = np.zeros(6)
        if bt is not None:
            tt = np.array(
                [
                    _number(bt.get(k, "0"), f"{here}: BasicTransform {k}")
                    for k in ("Dx", "Dy", "Dz", "Rx", "Ry", "Rz")
                ]
            )
        transform = tool_transform_si(tt[:3] * DIST_UNITS_M[du], tt[3:] * ANGLE_UNITS_RAD[au])
        matrix = transform @ (basic[0] * to_si)
        loads, source = basic[1], "Axis"
        if user is not None:
            user_si = user[0] * to_si
            scale = np.abs(user_si).max(axis=1, keepdims=True)
            worst = float((np.abs(user_si - matrix) / np.where(scale > 0, scale, 1.0)).max())
            if worst > AGREEMENT:
                raise CalibrationError(
                    f"{here}: the <UserAxis> rows differ from the <Axis> rows with the "
                    f"BasicTransform by {worst:.2g} of a row (more than {AGREEMENT:g})"
                )
    else:
        assert user is not None
        matrix, loads, source = user[0] * to_si, user[1], "UserAxis"
    _check_matrix(matrix, loads * to_si[:, 0], here)
    return SensorCalibration(
        path=where,
        serial=root.get("Serial", ""),
        body_style=root.get("BodyStyle", ""),
        family=root.get("Family", ""),
        part_number=cal.get("PartNumber", ""),
        cal_date=cal.get("CalDate", ""),
        force_units=fu,
        torque_units=tu,
        dist_units=du,
        matrix_si=matrix,
        max_load_si=loads * to_si[:, 0],
        source=source,
    )
