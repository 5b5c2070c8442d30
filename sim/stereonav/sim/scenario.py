"""Scenario presets (TOML) and the truth trajectory they define.

* ``load_preset(name_or_path, overrides)`` reads ``sim/stereonav/presets/<name>.toml`` (or a
  path), applies ``{"dotted.key": value}`` overrides, resolves ``camera.variant`` and
  validates everything against ``SCHEMA``; any unknown key or out-of-range value raises
  ``PresetError`` naming the dotted key. The result is a plain nested dict (TOML types:
  floats, ints, strings, bools, lists) with defaults filled in and one derived value,
  ``camera.focal_length_px`` = focal_length_mm * 1e3 / pixel_pitch_um.
* ``apply_override("camera.baseline_m=0.5")`` parses one CLI ``--set key=value`` (the value is a
  TOML literal; a bare word that is not valid TOML is taken as a string).
* ``simulate_truth(preset, seed)`` builds the truth trajectory (``Truth``).
* ``target_in_view_report(preset, truth)`` checks paper 000 assumption 4 (target stays in view).

Truth model (DESIGN.md sections 3-4):

1. Inspector (chief, carries the camera) and target (deputy) are two orbits propagated
   together with ``orbits.propagate`` (two-body + J2 when ``orbit.j2``); the relative motion is
   their nonlinear difference.
2. The inspector body B is inertially fixed (paper 000 assumption 2) and the camera C is
   fixed in B with dcm_CB = I (paper 000 mounting), so C is inertially fixed and dcm_CN is a
   constant. It is defined at t0 from the inspector's LVLH frame by ``inspector.pointing``
   (``relative.dcm_BN_from_lvlh``): "along_track" gives x_C = +along-track, y_C = +radial,
   z_C = -orbit normal; "target" / "target_midpoint" point x_C at the target at t0 / at
   mid-run, with y_C the radial direction made orthogonal.
3. With ``relative.frame = "camera"`` the preset's r0_m / v0_mps are the target's position and
   velocity relative to the left camera at t0 in C components, the velocity being the
   derivative seen in the inertially fixed C (= inertial relative velocity). With
   ``relative.frame = "orbits"`` both spacecraft come from their Keplerian elements.
4. Target attitude: Euler's equations + gravity gradient at the target's own ECI position
   (``attitude.propagate``), started from sigma_TC(t0) = target.sigma0 and omega_TN_T(t0) =
   target.omega0_deg_s. Because C is inertially fixed, omega_TC = omega_TN.
5. Monte Carlo dispersions are drawn from ``np.random.default_rng(seed)`` in a fixed order
   (attitude: 4 normals, rate: 3, position: 3, velocity: 3), whatever their sizes, so that a
   seed always yields the same draws. ``seed=None`` gives the nominal (undispersed) trajectory.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import attitude, orbits, relative
from .mrp import dcm_to_mrp, mrp_to_dcm, quat_to_mrp

__all__ = [
    "PresetError",
    "PRESET_DIR",
    "SCHEMA",
    "list_presets",
    "load_preset",
    "parse_override",
    "apply_override",
    "time_grid",
    "Truth",
    "simulate_truth",
    "target_in_view_report",
]

PRESET_DIR = Path(__file__).resolve().parent.parent / "presets"


class PresetError(ValueError):
    """A preset file or override is invalid; the message names the dotted key."""


# --------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Field:
    """One preset key: its type, allowed range, default (None = required or conditional) and meaning."""

    kind: str  # "float", "int", "str", "bool", "vec3", "vec3pos"
    doc: str
    default: Any = None
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple | None = None


def _f(doc, default=None, **kw) -> Field:
    """Float field."""
    return Field("float", doc, default, **kw)


def _i(doc, default=None, **kw) -> Field:
    """Integer field."""
    return Field("int", doc, default, **kw)


def _s(doc, default=None, choices=None) -> Field:
    """String field."""
    return Field("str", doc, default, choices=choices)


def _b(doc, default=None) -> Field:
    """Boolean field."""
    return Field("bool", doc, default)


def _v(doc, default=None, positive=False) -> Field:
    """3-vector field (list of three numbers), optionally all > 0."""
    return Field("vec3pos" if positive else "vec3", doc, default)


_ELEMENTS = {
    "a_km": _f("semi-major axis [km]", gt=orbits.R_EARTH / 1e3),
    "e": _f("eccentricity [-]", ge=0.0, lt=1.0),
    "i_deg": _f("inclination [deg]", ge=0.0, le=180.0),
    "raan_deg": _f("right ascension of the ascending node [deg]", ge=-360.0, le=360.0),
    "argp_deg": _f("argument of perigee [deg]", ge=-360.0, le=360.0),
    "M_deg": _f("mean anomaly at t0 [deg]", ge=-360.0, le=360.0),
}

_CAMERA_VARIANT_KEYS = ("focal_length_mm", "pixel_pitch_um", "baseline_m", "width_px", "height_px", "cx_px", "cy_px", "fov_deg", "pixel_noise_px", "matching_noise_px", "roi_width_px", "roi_height_px")

_CAMERA = {
    "focal_length_mm": _f("focal length [mm]", gt=0.0),
    "pixel_pitch_um": _f("pixel pitch [um]", gt=0.0),
    "baseline_m": _f("stereo baseline, left to right camera along y_C [m]", gt=0.0),
    "width_px": _i("sensor width [px] (virtual sensor for wide fields of view)", gt=0),
    "height_px": _i("sensor height [px]", gt=0),
    "cx_px": _f("principal point u [px] (default (width-1)/2)", ge=0.0),
    "cy_px": _f("principal point v [px] (default (height-1)/2)", ge=0.0),
    "fov_deg": _f("full cone angle in which the target must stay (paper 000 assumption 4) [deg]", gt=0.0, lt=180.0),
    "pixel_noise_px": _f("1-sigma feature localisation noise per image coordinate [px]", ge=0.0),
    "matching_noise_px": _f("1-sigma left-right matching (disparity) noise [px]", ge=0.0),
    "roi_width_px": _i("rendered region-of-interest width in image mode [px]", gt=0),
    "roi_height_px": _i("rendered region-of-interest height in image mode [px]", gt=0),
}

SCHEMA: dict[str, Field] = {
    "scenario.name": _s("preset name"),
    "scenario.description": _s("one-line description", default=""),
    "scenario.paper": _s("source paper in shared/seeds", default=""),
    "scenario.duration_s": _f("simulated time span [s]", gt=0.0),
    "scenario.dt_s": _f("frame interval [s]", gt=0.0),
    "orbit.model": _s("how the orbits are given", choices=("circular", "elements")),
    "orbit.j2": _b("include J2 in the truth orbits", default=True),
    "orbit.altitude_km": _f("circular orbit altitude above R_EARTH [km]", gt=0.0),
    "orbit.inclination_deg": _f("circular orbit inclination [deg]", ge=0.0, le=180.0),
    "orbit.raan_deg": _f("circular orbit RAAN [deg]", default=0.0, ge=-360.0, le=360.0),
    "orbit.arg_lat_deg": _f("argument of latitude of the inspector at t0 [deg]", default=0.0, ge=-360.0, le=360.0),
    **{f"orbit.chief.{k}": v for k, v in _ELEMENTS.items()},
    **{f"orbit.deputy.{k}": v for k, v in _ELEMENTS.items()},
    "inspector.pointing": _s("camera boresight at t0", default="along_track", choices=("along_track", "target", "target_midpoint")),
    "target.shape": _s("target geometry", choices=("cylinder", "cuboid", "point")),
    "target.length_m": _f("cylinder length along x_T [m]", gt=0.0),
    "target.radius_m": _f("cylinder radius [m]", gt=0.0),
    "target.size_m": _v("cuboid edge lengths along x_T, y_T, z_T [m]", positive=True),
    "target.mass_kg": _f("target mass [kg]", gt=0.0),
    "target.inertia_kgm2": _v("principal moments of inertia about x_T, y_T, z_T [kg m^2]", positive=True),
    "target.omega0_deg_s": _v("initial angular velocity omega_TN_T [deg/s]", default=[0.0, 0.0, 0.0]),
    "target.sigma0": _v("initial attitude MRP sigma_TC (target relative to camera)", default=[0.0, 0.0, 0.0]),
    "target.landmarks": _i("number of surface landmarks", default=1, ge=1),
    "target.gravity_gradient": _b("apply the gravity-gradient torque", default=True),
    "relative.frame": _s("frame of r0/v0", choices=("camera", "orbits")),
    "relative.r0_m": _v("target position relative to the left camera at t0, C components [m]"),
    "relative.v0_mps": _v("its derivative seen in the inertially fixed C at t0 [m/s]"),
    "camera.variant": _s("name of a [camera.variants.*] table to apply"),
    **{f"camera.{k}": v for k, v in _CAMERA.items()},
    **{f"camera.variants.*.{k}": v for k, v in _CAMERA.items()},
    "measurements.inlier_ratio": _f("share w of correct correspondences [-]", default=1.0, gt=0.0, le=1.0),
    "measurements.outlier_temporal_fraction": _f("share of outliers that are wrong temporal correspondences (rest: wrong stereo matches) [-]", default=0.5, ge=0.0, le=1.0),
    "measurements.p_lost_per_frame": _f("probability a landmark is not detected in a frame [-]", default=0.0, ge=0.0, lt=1.0),
    "measurements.key_frame_spacing": _i("frames between compared stereo frames [-]", default=1, ge=1),
    "estimator.method": _s("frame-linking estimator", default="fast", choices=("fast", "paper")),
    "estimator.sample_size": _i("RANSAC sample size n [-]", default=5, ge=2),
    "estimator.max_iterations": _i("RANSAC hard iteration bound k_max [-]", default=1000, ge=1),
    "estimator.confidence": _f("RANSAC success probability for the adaptive k [-]", default=0.999, gt=0.0, lt=1.0),
    "estimator.inlier_threshold_px": _f("inlier residual threshold [px]", default=1.0, gt=0.0),
    "estimator.de_population": _i("differential-evolution population size [-]", default=30, ge=4),
    "estimator.de_generations": _i("differential-evolution generations [-]", default=100, ge=1),
    "estimator.de_F": _f("differential-evolution mutation factor F [-]", default=0.7, gt=0.0, le=2.0),
    "estimator.de_CR": _f("differential-evolution crossover rate CR [-]", default=0.9, ge=0.0, le=1.0),
    "estimator.min_inlier_ratio": _f("lowest inlier share the RANSAC iteration cap is sized for (eq 16); 0: cap = max_iterations [-]", default=0.0, ge=0.0, le=1.0),
    "estimator.max_points": _i("per-frame point budget: rows beyond it are not used (bounds the cost; docs/robustness.md) [-]", default=256, ge=3, le=256),  # le: cap::kMaxLandmarks (capacities.hpp)
    "filter.initial_position_error_m": _f("1-sigma initial position error per axis [m]", ge=0.0),
    "filter.initial_velocity_error_mps": _f("1-sigma initial velocity error per axis [m/s]", ge=0.0),
    "filter.process_noise_mps2": _f("1-sigma unmodelled acceleration per axis [m/s^2]", ge=0.0),
    # paper 001 monocular pose (kind = "separation"; stereonav.montecarlo.separation, docs/monopose.md)
    "mono.markers": _s("marker points m_i of the mono-pose estimator", default="corners", choices=("corners", "landmarks")),
    "mono.visibility": _s("which markers are seen: 'faces' (on a face towards the camera) or 'all'", default="faces", choices=("faces", "all")),
    "mono.de_population": _i("DE population over the Krylov angles [-]", default=30, ge=4, le=64),
    "mono.de_generations": _i("DE generations [-]", default=100, ge=1, le=1000),
    "mono.de_F": _f("DE mutation factor F [-]", default=0.7, gt=0.0, le=2.0),
    "mono.de_CR": _f("DE crossover rate CR [-]", default=0.9, ge=0.0, le=1.0),
    "mono.de_strategy": _s("DE strategy", default="rand1bin", choices=("rand1bin", "best1bin")),
    "mono.prior_half_width_deg": _f("half-width of the DE box about the dynamics prior [deg]", default=5.0, gt=0.0, le=180.0),
    "mono.target_rms_px": _f("stop the DE once the RMS misfit is below this (0: all generations) [px]", default=0.0, ge=0.0),
    "mono.rk4_steps": _i("RK4 steps per frame of the dynamics prediction [-]", default=4, ge=1, le=1000),
    "mono.gross_error_deg": _f("attitude error counted as a failure (wrong minimum) [deg]", default=5.0, gt=0.0),
    "filter.stereo_model": _s("second filter step: 'decorrelated' from the bearing (DESIGN.md 5.7, the filter's default), the paper's 'independent', "
                              "or 'disparity' (the pixels: the disparity decorrelated from the bearing, Gaussian at any range)",
                              choices=("decorrelated", "independent", "disparity")),
    "filter.dynamics": _s("the filter's mean dynamics: paper 002 eq 4 ('eq4', the filter's default), or the nonlinear relative "
                          "motion it linearises, 'two_body' or 'two_body_j2' (docs/filter.md section 1)",
                          choices=("eq4", "two_body", "two_body_j2")),
    "montecarlo.kind": _s("campaign kind: trial, summary and report (stereonav.montecarlo.kinds)", default="debris",
                          choices=("debris", "formation", "separation")),
    "montecarlo.trials": _i("number of Monte Carlo trials", default=100, ge=1),
    "montecarlo.seed": _i("base seed of the campaign", default=0, ge=0),
    "montecarlo.attitude_dispersion": _s("initial-attitude dispersion", default="none", choices=("none", "gaussian", "uniform")),
    "montecarlo.attitude_sigma_deg": _f("1-sigma per-axis small rotation for 'gaussian' [deg]", default=0.0, ge=0.0),
    "montecarlo.omega_sigma_deg_s": _f("1-sigma per-axis rate dispersion [deg/s]", default=0.0, ge=0.0),
    "montecarlo.r0_sigma_m": _f("1-sigma per-axis initial relative position dispersion [m]", default=0.0, ge=0.0),
    "montecarlo.v0_sigma_mps": _f("1-sigma per-axis initial relative velocity dispersion [m/s]", default=0.0, ge=0.0),
}

DERIVED = {"camera.focal_length_px": "focal_length_mm * 1e3 / pixel_pitch_um [px]"}

# Keys required in every preset; others are conditional (see _check_conditional) or defaulted.
_REQUIRED = ("scenario.name", "scenario.duration_s", "scenario.dt_s", "orbit.model", "target.shape", "relative.frame", "camera.focal_length_mm", "camera.pixel_pitch_um", "camera.baseline_m", "camera.width_px", "camera.height_px", "camera.fov_deg", "camera.pixel_noise_px")


# --------------------------------------------------------------------------------------
# Nested-dict helpers
# --------------------------------------------------------------------------------------


def _flatten(d: Mapping, prefix: str = "") -> dict[str, Any]:
    """Flatten nested tables to {"a.b.c": value} (lists are values, not tables)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            if not v:
                out[key] = v
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _get(d: Mapping, key: str, default=None):
    """Value at a dotted key, or ``default``."""
    node: Any = d
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return default
        node = node[part]
    return node


def _set(d: dict, key: str, value) -> None:
    """Set a dotted key, creating intermediate tables."""
    parts = key.split(".")
    node = d
    for i, part in enumerate(parts[:-1]):
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise PresetError(f"{'.'.join(parts[: i + 1])} is a value, not a table; cannot set {key}")
        node = nxt
    node[parts[-1]] = value


def _delete(d: dict, key: str) -> None:
    """Remove a dotted key if present."""
    parts = key.split(".")
    node = d
    for part in parts[:-1]:
        node = node.get(part)
        if not isinstance(node, dict):
            return
    node.pop(parts[-1], None)


def _schema_key(key: str) -> str | None:
    """Schema entry matching a dotted key ("*" matches one table name), or None."""
    if key in SCHEMA:
        return key
    parts = key.split(".")
    if len(parts) == 4 and parts[0] == "camera" and parts[1] == "variants":
        pattern = f"camera.variants.*.{parts[3]}"
        if pattern in SCHEMA:
            return pattern
    return None


def _is_table_prefix(key: str) -> bool:
    """True if ``key`` names a table of the schema (e.g. "camera" or "camera.variants.f80")."""
    parts = key.split(".")
    if parts[:2] == ["camera", "variants"] and len(parts) <= 3:
        return True
    return any(s.startswith(key + ".") for s in SCHEMA)


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _fmt(value) -> str:
    """Render a value as in the error messages ("camera.baseline_m = -1: ...")."""
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if not isinstance(value, (int, float)) else f"{value:g}"


def _coerce(key: str, f: Field, value):
    """Check a value's type against its field and return it normalised (ints -> floats etc.)."""
    is_num = isinstance(value, (int, float)) and not isinstance(value, bool)
    if f.kind == "float":
        if not is_num:
            raise PresetError(f"{key} = {_fmt(value)}: must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise PresetError(f"{key} = {_fmt(value)}: must be finite")
    elif f.kind == "int":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise PresetError(f"{key} = {_fmt(value)}: must be an integer")
    elif f.kind == "str":
        if not isinstance(value, str):
            raise PresetError(f"{key} = {_fmt(value)}: must be a string")
    elif f.kind == "bool":
        if not isinstance(value, bool):
            raise PresetError(f"{key} = {_fmt(value)}: must be true or false")
    elif f.kind in ("vec3", "vec3pos"):
        ok = isinstance(value, (list, tuple)) and len(value) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
        if not ok:
            raise PresetError(f"{key} = {_fmt(value)}: must be a list of three finite numbers")
        value = [float(x) for x in value]
        if f.kind == "vec3pos" and min(value) <= 0.0:
            raise PresetError(f"{key} = {_fmt(value)}: all components must be > 0")
    return value


def _check_range(key: str, f: Field, value) -> None:
    """Raise PresetError if a scalar value violates the field's bounds or choices."""
    if f.choices is not None and value not in f.choices:
        raise PresetError(f"{key} = {_fmt(value)}: must be one of {', '.join(_fmt(c) for c in f.choices)}")
    if f.kind not in ("float", "int"):
        return
    for bound, op, text in ((f.gt, lambda a, b: a > b, ">"), (f.ge, lambda a, b: a >= b, ">="), (f.lt, lambda a, b: a < b, "<"), (f.le, lambda a, b: a <= b, "<=")):
        if bound is not None and not op(value, bound):
            raise PresetError(f"{key} = {_fmt(value)}: must be {text} {bound:g}")


def _validate_keys(preset: dict) -> None:
    """Type- and range-check every key present; unknown keys raise PresetError (in place: values normalised)."""
    for key, value in _flatten(preset).items():
        if key in DERIVED:
            raise PresetError(f"{key} is derived ({DERIVED[key]}); set its inputs instead")
        skey = _schema_key(key)
        if skey is None:
            if isinstance(value, Mapping) and _is_table_prefix(key):
                continue
            raise PresetError(f"{key}: unknown key")
        f = SCHEMA[skey]
        value = _coerce(key, f, value)
        _check_range(key, f, value)
        _set(preset, key, value)


def _require(preset: dict, keys, why: str = "") -> None:
    """Raise PresetError for the first missing dotted key."""
    for key in keys:
        if _get(preset, key) is None:
            raise PresetError(f"{key}: missing (required{why})")


def _forbid(preset: dict, keys, why: str) -> None:
    """Raise PresetError if any of the keys is present."""
    for key in keys:
        if _get(preset, key) is not None:
            raise PresetError(f"{key}: not used {why}; remove it")


def _check_conditional(p: dict) -> None:
    """Cross-field rules: which keys each model needs, and physical consistency."""
    _require(p, _REQUIRED)
    dur, dt = p["scenario"]["duration_s"], p["scenario"]["dt_s"]
    if dt > dur:
        raise PresetError(f"scenario.dt_s = {dt:g}: must be <= scenario.duration_s ({dur:g})")
    elem_keys = [f"orbit.{w}.{k}" for w in ("chief", "deputy") for k in _ELEMENTS]
    if p["orbit"]["model"] == "circular":
        _require(p, ("orbit.altitude_km", "orbit.inclination_deg"), ' with orbit.model = "circular"')
        _forbid(p, elem_keys, 'with orbit.model = "circular"')
        if p["relative"]["frame"] != "camera":
            raise PresetError('relative.frame = "orbits": needs orbit.model = "elements"')
    else:
        _require(p, elem_keys, ' with orbit.model = "elements"')
        _forbid(p, ("orbit.altitude_km", "orbit.inclination_deg"), 'with orbit.model = "elements"')
        if p["relative"]["frame"] != "orbits":
            raise PresetError('relative.frame = "camera": orbit.model = "elements" defines the deputy; use relative.frame = "orbits"')
    if p["relative"]["frame"] == "camera":
        _require(p, ("relative.r0_m", "relative.v0_mps"), ' with relative.frame = "camera"')
        if np.linalg.norm(p["relative"]["r0_m"]) == 0.0:
            raise PresetError("relative.r0_m = [0, 0, 0]: target cannot sit at the camera")
    else:
        _forbid(p, ("relative.r0_m", "relative.v0_mps"), 'with relative.frame = "orbits"')
    if p["inspector"]["pointing"] != "along_track" and p["relative"]["frame"] != "orbits":
        raise PresetError(f'inspector.pointing = "{p["inspector"]["pointing"]}": only with relative.frame = "orbits" (camera-frame r0 needs a fixed pointing)')
    shape = p["target"]["shape"]
    if shape == "cylinder":
        _require(p, ("target.length_m", "target.radius_m"), ' for target.shape = "cylinder"')
    elif shape == "cuboid":
        _require(p, ("target.size_m",), ' for target.shape = "cuboid"')
    if shape != "point":
        _require(p, ("target.mass_kg", "target.inertia_kgm2"), f' for target.shape = "{shape}"')
    inertia = _get(p, "target.inertia_kgm2")
    if inertia is not None:
        a, b, c = inertia
        if a + b < c or b + c < a or c + a < b:
            raise PresetError(f"target.inertia_kgm2 = {_fmt(inertia)}: violates the triangle inequality of principal moments")
    sig = np.linalg.norm(p["target"]["sigma0"])
    if sig > 1.0 + 1e-12:
        raise PresetError(f"target.sigma0 = {_fmt(p['target']['sigma0'])}: use the short set (|sigma0| <= 1)")
    if _get(p, "montecarlo.attitude_dispersion") == "gaussian" and p["montecarlo"]["attitude_sigma_deg"] <= 0.0:
        raise PresetError('montecarlo.attitude_sigma_deg = 0: must be > 0 with attitude_dispersion = "gaussian"')


def _resolve_variant(p: dict, overridden: set[str], file_camera: Mapping) -> None:
    """Copy the selected [camera.variants.<name>] values into [camera] (explicit overrides win)."""
    name = _get(p, "camera.variant")
    if name is None:
        return
    variants = _get(p, "camera.variants", {})
    if name not in variants:
        raise PresetError(f'camera.variant = "{name}": no table [camera.variants.{name}] (have: {", ".join(sorted(variants)) or "none"})')
    for k, v in variants[name].items():
        key = f"camera.{k}"
        if key in overridden:
            continue
        if k in file_camera and file_camera[k] != v:
            raise PresetError(f"{key} = {_fmt(file_camera[k])}: conflicts with camera.variants.{name}.{k} = {_fmt(v)}")
        p["camera"][k] = v


def _fill_defaults(p: dict) -> None:
    """Insert schema defaults for absent keys, principal point at the sensor centre, and derived values."""
    for key, f in SCHEMA.items():
        if "*" in key or f.default is None:
            continue
        if _get(p, key) is None:
            _set(p, key, copy.deepcopy(f.default))
    cam = p["camera"]
    cam.setdefault("cx_px", (cam["width_px"] - 1) / 2.0)
    cam.setdefault("cy_px", (cam["height_px"] - 1) / 2.0)
    cam.setdefault("matching_noise_px", cam["pixel_noise_px"])
    cam["focal_length_px"] = cam["focal_length_mm"] * 1e3 / cam["pixel_pitch_um"]


def _finalise(raw: Mapping, overrides: Mapping[str, Any] | None) -> dict:
    """Validate a raw preset dict, apply overrides, resolve the camera variant, fill defaults."""
    p = copy.deepcopy(dict(raw))
    for key in DERIVED:
        _delete(p, key)
    _validate_keys(p)
    file_camera = dict(p.get("camera", {}))
    overridden: set[str] = set()
    for key, value in (overrides or {}).items():
        if not isinstance(key, str) or not key:
            raise PresetError(f"override key {key!r}: must be a dotted string")
        if key in DERIVED:
            raise PresetError(f"{key} is derived ({DERIVED[key]}); set its inputs instead")
        skey = _schema_key(key)
        if skey is None:
            raise PresetError(f"{key}: unknown key")
        value = _coerce(key, SCHEMA[skey], value)
        _check_range(key, SCHEMA[skey], value)
        _set(p, key, value)
        overridden.add(key)
    _resolve_variant(p, overridden, file_camera)
    _fill_defaults(p)
    _check_conditional(p)
    return p


# --------------------------------------------------------------------------------------
# Public loader API
# --------------------------------------------------------------------------------------


def list_presets() -> list[str]:
    """Names of the bundled presets (files sim/stereonav/presets/*.toml), sorted."""
    return sorted(f.stem for f in PRESET_DIR.glob("*.toml"))


def _preset_path(name_or_path: str | Path) -> Path:
    """Resolve a preset name or a path to an existing TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise PresetError(f"preset file {p} does not exist")
        return p
    cand = PRESET_DIR / f"{name_or_path}.toml"
    if not cand.is_file():
        raise PresetError(f'unknown preset "{name_or_path}" (available: {", ".join(list_presets())})')
    return cand


def load_preset(name_or_path: str | Path | Mapping, overrides: Mapping[str, Any] | None = None) -> dict:
    """Load, override and validate a preset (see module docstring); raises PresetError.

    ``name_or_path``: a bundled preset name ("debris-approach"), a path to a TOML file, or an
    already-loaded preset dict (re-validated, e.g. to apply more overrides).
    ``overrides``: {"dotted.key": value}, e.g. from ``apply_override``.
    """
    if isinstance(name_or_path, Mapping):
        raw = name_or_path
    else:
        path = _preset_path(name_or_path)
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise PresetError(f"{path}: invalid TOML: {exc}") from exc
    return _finalise(raw, overrides)


_ASSIGN = re.compile(r"^\s*([A-Za-z0-9_\-]+(?:\.[A-Za-z0-9_\-]+)*)\s*=\s*(.*?)\s*$", re.S)


def parse_override(assignment: str) -> tuple[str, Any]:
    """Parse "dotted.key=value" into (key, value); the value is a TOML literal (0.5, [1, 2, 3],
    true, "text"), and a bare word that is not valid TOML is taken as a string."""
    m = _ASSIGN.match(assignment) if isinstance(assignment, str) else None
    if m is None or m.group(2) == "":
        raise PresetError(f"override {assignment!r}: expected key=value, e.g. camera.baseline_m=0.5")
    key, text = m.group(1), m.group(2)
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_\-]*", text) is None:
            raise PresetError(f"{key} = {text}: not a TOML literal") from None
        value = text
    return key, value


def apply_override(assignment: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Parse one CLI ``--set key=value`` and add it to (a copy of) ``overrides``; returns the dict
    to pass to ``load_preset``. The key is checked against the schema here already."""
    key, value = parse_override(assignment)
    if key in DERIVED:
        raise PresetError(f"{key} is derived ({DERIVED[key]}); set its inputs instead")
    if _schema_key(key) is None:
        raise PresetError(f"{key}: unknown key")
    out = dict(overrides or {})
    out[key] = value
    return out


# --------------------------------------------------------------------------------------
# Truth trajectory
# --------------------------------------------------------------------------------------


@dataclass
class Truth:
    """Truth trajectory of one run (frame notation of DESIGN.md section 3)."""

    t: np.ndarray  # (K,) [s]
    r_TC_C: np.ndarray  # (K,3) [m] target centre of mass relative to the left camera, C components
    v_TC_C: np.ndarray  # (K,3) [m/s] its time derivative seen in the (inertially fixed) camera frame
    sigma_TC: np.ndarray  # (K,3) MRP of T relative to C: mrp_to_dcm(sigma_TC) = dcm_TC (C -> T components)
    omega_TC_T: np.ndarray  # (K,3) [rad/s] angular velocity of T relative to C (= relative to N), T components
    r_CN_N: np.ndarray  # (K,3) [m] inspector (camera) position, ECI
    dcm_CN: np.ndarray  # (3,3) fixed camera attitude
    r_TN_N: np.ndarray = field(default=None)  # (K,3) [m] target centre of mass, ECI
    seed: int | None = None  # seed the dispersions were drawn from (None = nominal)


def time_grid(preset: Mapping) -> np.ndarray:
    """Frame times t_k = k dt_s, k = 0..round(duration_s/dt_s) [s] (K = duration/dt + 1 samples)."""
    dur, dt = preset["scenario"]["duration_s"], preset["scenario"]["dt_s"]
    return dt * np.arange(int(round(dur / dt)) + 1)


def _chief_state(preset: Mapping):
    """Inspector ECI state at t0: a circular orbit or the chief's Keplerian elements."""
    o = preset["orbit"]
    if o["model"] == "circular":
        return orbits.circular_orbit_rv(o["altitude_km"] * 1e3, math.radians(o["inclination_deg"]), math.radians(o["raan_deg"]), math.radians(o["arg_lat_deg"]))
    return _elements_rv(o["chief"])


def _elements_rv(el: Mapping):
    """ECI state of a [orbit.chief]/[orbit.deputy] table."""
    return orbits.elements_to_rv(el["a_km"] * 1e3, el["e"], math.radians(el["i_deg"]), math.radians(el["raan_deg"]), math.radians(el["argp_deg"]), math.radians(el["M_deg"]))


@dataclass
class _Dispersion:
    """Monte Carlo draws for one trial (all in SI units)."""

    dsigma: np.ndarray  # MRP applied after the nominal sigma_TC0 (or the uniform attitude)
    uniform: bool
    domega: np.ndarray  # [rad/s]
    dr: np.ndarray  # [m]
    dv: np.ndarray  # [m/s]


def _draw_dispersion(preset: Mapping, seed: int | None) -> _Dispersion:
    """Draw the trial's dispersions from default_rng(seed) in a fixed order (module docstring, item 5)."""
    zero = np.zeros(3)
    if seed is None:
        return _Dispersion(zero, False, zero, zero, zero)
    mc = preset["montecarlo"]
    rng = np.random.default_rng(seed)
    g4 = rng.standard_normal(4)
    g_w, g_r, g_v = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
    mode = mc["attitude_dispersion"]
    if mode == "uniform":  # normalised 4-D Gaussian = uniform on SO(3) (Shoemake / Muller)
        dsigma, uniform = quat_to_mrp(g4), True
    elif mode == "gaussian":  # rotation vector phi ~ N(0, s^2 I), MRP = e tan(|phi|/4)
        phi = math.radians(mc["attitude_sigma_deg"]) * g4[:3]
        ang = np.linalg.norm(phi)
        dsigma, uniform = (phi / ang * math.tan(ang / 4.0) if ang > 0 else zero), False
    else:
        dsigma, uniform = zero, False
    return _Dispersion(dsigma, uniform, math.radians(mc["omega_sigma_deg_s"]) * g_w, mc["r0_sigma_m"] * g_r, mc["v0_sigma_mps"] * g_v)


def _initial_relative(preset: Mapping, rc0, vc0, disp: _Dispersion, t: np.ndarray, j2: bool):
    """Target ECI state at t0 and the fixed camera attitude dcm_CN (module docstring, items 2-3)."""
    pointing = preset["inspector"]["pointing"]
    if preset["relative"]["frame"] == "camera":
        dcm_CN = relative.dcm_CN_from_body(relative.dcm_BN_from_lvlh(rc0, vc0, pointing))
        r0_C = np.asarray(preset["relative"]["r0_m"]) + disp.dr
        v0_C = np.asarray(preset["relative"]["v0_mps"]) + disp.dv
        return rc0 + dcm_CN.T @ r0_C, vc0 + dcm_CN.T @ v0_C, dcm_CN
    rd0, vd0 = _elements_rv(preset["orbit"]["deputy"])
    rd0, vd0 = rd0 + disp.dr, vd0 + disp.dv  # isotropic draws: the same in N or C axes
    if pointing == "target_midpoint":
        t_mid = np.array([t[0], 0.5 * (t[0] + t[-1])])
        r, _ = orbits.propagate(np.stack([rc0, rd0]), np.stack([vc0, vd0]), t_mid, j2=j2)
        los = r[-1, 1] - r[-1, 0]
    else:  # "target" (and "along_track", which ignores los)
        los = rd0 - rc0
    dcm_CN = relative.dcm_CN_from_body(relative.dcm_BN_from_lvlh(rc0, vc0, pointing if pointing == "along_track" else "target", los))
    return rd0, vd0, dcm_CN


def _target_attitude(preset: Mapping, dcm_CN: np.ndarray, r_TN_N: np.ndarray, t: np.ndarray, disp: _Dispersion):
    """sigma_TC (K,3) and omega_TC_T (K,3) from attitude.propagate (module docstring, item 4)."""
    tg = preset["target"]
    K = t.size
    if disp.uniform:  # uniform attitude replaces the nominal one
        dcm_TC0 = mrp_to_dcm(disp.dsigma)
    else:  # small rotation applied after the nominal: [TC] = [T T_nom][T_nom C]
        dcm_TC0 = mrp_to_dcm(disp.dsigma) @ mrp_to_dcm(tg["sigma0"])
    omega0 = np.radians(tg["omega0_deg_s"]) + disp.domega
    if tg["shape"] == "point" and _get(tg, "inertia_kgm2") is None:
        return np.tile(dcm_to_mrp(dcm_TC0), (K, 1)), np.zeros((K, 3))
    sigma_TN0 = dcm_to_mrp(dcm_TC0 @ dcm_CN)
    r_N = r_TN_N if tg["gravity_gradient"] else None
    # truth tolerances from the accuracy budget of attitude.TRUTH_RTOL (docs/montecarlo.md)
    sigma_TN, omega_TN_T = attitude.propagate(sigma_TN0, omega0, tg["inertia_kgm2"], t, r_N=r_N,
                                              rtol=attitude.TRUTH_RTOL, atol=attitude.TRUTH_ATOL)
    dcm_TC = mrp_to_dcm(sigma_TN) @ dcm_CN.T
    return dcm_to_mrp(dcm_TC), omega_TN_T


def simulate_truth(preset: Mapping, seed: int | None = None) -> Truth:
    """Truth trajectory of a validated preset; dispersions from ``np.random.default_rng(seed)``.

    Translation: nonlinear difference of the two propagated orbits (``orbits.propagate`` with
    J2 per ``orbit.j2``), expressed in the inertially fixed camera frame. Attitude:
    ``attitude.propagate`` with the gravity gradient at the target's ECI position. See the
    module docstring for frames and the dispersion draw order. ``seed=None``: nominal run.
    """
    if not isinstance(preset, Mapping) or "scenario" not in preset:
        raise ValueError("preset must be a dict returned by load_preset")
    t = time_grid(preset)
    j2 = bool(preset["orbit"]["j2"])
    disp = _draw_dispersion(preset, seed)
    rc0, vc0 = _chief_state(preset)
    rd0, vd0, dcm_CN = _initial_relative(preset, rc0, vc0, disp, t, j2)
    r, v = orbits.propagate(np.stack([rc0, rd0]), np.stack([vc0, vd0]), t, j2=j2)
    r_TC_C, v_TC_C = relative.inertial_to_camera(dcm_CN, r[:, 1] - r[:, 0], v[:, 1] - v[:, 0])
    sigma_TC, omega_TC_T = _target_attitude(preset, dcm_CN, r[:, 1], t, disp)
    return Truth(t=t, r_TC_C=r_TC_C, v_TC_C=v_TC_C, sigma_TC=sigma_TC, omega_TC_T=omega_TC_T, r_CN_N=r[:, 0].copy(), dcm_CN=dcm_CN, r_TN_N=r[:, 1].copy(), seed=seed)


def _bounding_radius(target: Mapping) -> float:
    """Radius of the sphere about the centre of mass that encloses the target [m]."""
    shape = target["shape"]
    if shape == "cylinder":
        return math.hypot(target["length_m"] / 2.0, target["radius_m"])
    if shape == "cuboid":
        return 0.5 * float(np.linalg.norm(target["size_m"]))
    return 0.0


def target_in_view_report(preset: Mapping, truth: Truth) -> dict[str, Any]:
    """Check paper 000 assumption 4 (the target stays in the camera's field of view).

    Off-boresight angle of the centre of mass, theta = atan2(sqrt(y^2 + z^2), x) in C, against
    the half cone angle camera.fov_deg / 2; ``theta_edge`` adds the angular radius
    asin(R_b / range) of the target's bounding sphere (fully in view while theta_edge <= half).
    Returns a dict: off_boresight_deg (K,), off_boresight_edge_deg (K,), half_angle_deg,
    in_view (K,) bool, all_in_view, t_exit_s (first time the centre leaves, or None),
    t_edge_exit_s (first time part of the target leaves, or None), max_off_boresight_deg,
    range_m (K,), min_range_m, t_min_range_s, and the state at the end of the run.
    """
    r = np.asarray(truth.r_TC_C)
    t = np.asarray(truth.t)
    rng_m = np.linalg.norm(r, axis=1)
    theta = np.degrees(np.arctan2(np.hypot(r[:, 1], r[:, 2]), r[:, 0]))
    rb = _bounding_radius(preset["target"])
    theta_edge = theta + np.degrees(np.arcsin(np.clip(rb / rng_m, 0.0, 1.0)))
    half = preset["camera"]["fov_deg"] / 2.0
    inside = theta <= half
    edge_inside = theta_edge <= half
    k_min = int(np.argmin(rng_m))
    return {
        "off_boresight_deg": theta,
        "off_boresight_edge_deg": theta_edge,
        "half_angle_deg": half,
        "in_view": inside,
        "all_in_view": bool(np.all(inside)),
        "t_exit_s": None if inside.all() else float(t[np.argmin(inside)]),
        "t_edge_exit_s": None if edge_inside.all() else float(t[np.argmin(edge_inside)]),
        "max_off_boresight_deg": float(theta.max()),
        "range_m": rng_m,
        "min_range_m": float(rng_m[k_min]),
        "t_min_range_s": float(t[k_min]),
        "r_TC_C_end_m": r[-1].copy(),
        "off_boresight_end_deg": float(theta[-1]),
    }
