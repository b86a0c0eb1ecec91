"""Simulation results as xarray Datasets (degrees and units attributes at this edge)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from jax.typing import ArrayLike

from rlvsim.sim.status import Status

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr
    from matplotlib.figure import Figure

    from rlvsim.dynamics.outputs import FlightOutputs
    from rlvsim.scenario import Scenario
    from rlvsim.sim.closed_loop import ClosedLoop, Records

R2D = 180.0 / math.pi

#: FlightOutputs field -> (variable name, units, factor from SI, long name); vector
#: fields get a dimension (name, labels).
SCALARS = [
    ("latitude", "latitude", "deg", R2D, "geodetic latitude"),
    ("longitude", "longitude", "deg", R2D, "longitude"),
    ("altitude", "altitude", "m", 1.0, "altitude above the ellipsoid / sphere / flat ground"),
    ("roll", "roll", "deg", R2D, "roll angle phi relative to local NED (3-2-1 Euler)"),
    ("pitch", "pitch", "deg", R2D, "pitch angle theta relative to local NED (3-2-1 Euler)"),
    ("yaw", "yaw", "deg", R2D, "yaw angle psi relative to local NED (3-2-1 Euler)"),
    ("alpha", "alpha", "deg", R2D, "angle of attack"),
    ("beta", "beta", "deg", R2D, "sideslip angle"),
    ("bank", "bank", "deg", R2D, "bank angle mu of the wind axes about the air-relative velocity"),
    ("flight_path_angle", "flight_path_angle", "deg", R2D, "flight-path angle gamma of the Earth-relative velocity"),
    ("heading", "heading", "deg", R2D, "heading angle chi of the Earth-relative velocity, from north"),
    ("true_airspeed", "true_airspeed", "m/s", 1.0, "speed relative to the air mass"),
    ("mach", "mach", "1", 1.0, "Mach number"),
    ("dynamic_pressure", "dynamic_pressure", "Pa", 1.0, "dynamic pressure"),
    ("gravity", "local_gravity", "m/s2", 1.0, "magnitude of the gravitational acceleration"),
    ("density", "air_density", "kg/m3", 1.0, "air density"),
    ("speed_of_sound", "speed_of_sound", "m/s", 1.0, "speed of sound"),
    ("pressure", "air_pressure", "Pa", 1.0, "ambient pressure"),
    ("temperature", "air_temperature", "K", 1.0, "ambient temperature"),
]
VECTORS = [
    (
        "position_E",
        "position_ecef",
        "m",
        1.0,
        "Earth-fixed position (flat Earth: north, east, down from origin)",
        "xyz",
    ),
    ("velocity_ned", "velocity_ned", "m/s", 1.0, "velocity relative to the Earth in local NED axes", "ned"),
    ("euler_rates", "euler_rates", "deg/s", R2D, "roll, pitch, yaw angle rates", "channel"),
    ("omega_BI_B", "body_rate", "deg/s", R2D, "body angular rate relative to inertial space (p, q, r)", "body_axis"),
    ("deflection", "deflection", "deg", R2D, "control-surface deflection", "surface"),
    ("aero_force_B", "aero_force_body", "N", 1.0, "aerodynamic force in body axes", "xyz"),
    (
        "aero_moment_B",
        "aero_moment_body",
        "N m",
        1.0,
        "aerodynamic moment about the centre of mass, body axes",
        "body_axis",
    ),
]
LABELS = {
    "xyz": ["x", "y", "z"],
    "ned": ["north", "east", "down"],
    "channel": ["roll", "pitch", "yaw"],
    "body_axis": ["roll", "pitch", "yaw"],
    "surface": ["aileron", "elevator", "rudder"],
}


@dataclass
class SimulationResult:
    """A run's history (``dataset``), why it ended (``status``) and when it failed
    (``t_fail``, s; None for a completed run).

    ``dataset`` is an xarray Dataset over ``time`` (s) whose every variable carries its
    ``units`` attribute: degrees at this edge for the angles and angle rates (roll, pitch,
    yaw as 3-2-1 Euler angles relative to local NED; alpha, beta, bank; deflections and
    commands; the tracking error), SI for the rest (altitude in m, velocities in m/s in
    local NED axes, body rates in deg/s in body axes, pressures in Pa). The variables and
    their frames are listed in ``SCALARS`` and ``VECTORS`` of this module (docs/frames.md).
    """

    dataset: xr.Dataset
    status: Status
    t_fail: float | None
    scenario: str
    controller: str
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        return self.status == Status.COMPLETED

    def plot(self) -> Figure:
        """A matplotlib Figure of the run (``rlvsim.analysis.plots.plot_run``): attitude (and
        command), tracking error, deflections, and tau or throttle; only the panels whose
        variables the run recorded."""
        from rlvsim.analysis.plots import plot_run

        return plot_run(self.dataset)

    def metrics(self, t_start: float = 2.0, scenario: Scenario | str | Path | None = None) -> pd.DataFrame:
        """The standard metrics of the run: the table of ``rlvsim compare``, one row per
        channel, the columns of ``rlvsim.analysis.run_table.COLUMNS`` over ``t >= t_start``
        (s), ``attrs["units"]`` column -> unit (docs/metrics.md).

        ``scenario``: the flown scenario (a ``Scenario``, a TOML path or a shipped name)
        for the step metrics, which need the structure of its ``[reference]`` (an offset
        plus one step or doublet), not only the recorded command. Without it, settling
        time and overshoot are NaN with the reason ``not a step reference (no scenario
        given)``; every other column is as ``compare`` gives it."""
        from rlvsim.analysis.run_table import metrics_of

        if scenario is not None and not hasattr(scenario, "spec"):
            from rlvsim.scenario import load_scenario

            scenario = load_scenario(scenario)
        flown = cast("Scenario | None", scenario)  # a Scenario (or what stands for one: it has .spec)
        if flown is not None and flown.name != self.scenario:
            raise ValueError(f"metrics(scenario=...): the run flew scenario {self.scenario!r}, not {flown.name!r}")
        return metrics_of(self.dataset, flown, t_start)

    def to_netcdf(self, path: str | Path) -> Path:
        """Write the dataset to ``path``; a folder (existing, or given with a trailing ``/``) gets
        ``<scenario>_<controller>.nc``, the name sanitised (``rlvsim.config.output_path``)."""
        from rlvsim.config import output_path

        if Path(path).is_dir() or str(path).endswith(("/", "\\")):
            path = output_path(path, self.scenario, self.controller, suffix=".nc")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.dataset.to_netcdf(path, engine="netcdf4")
        return path


def flight_dataset(times: ArrayLike, meas: FlightOutputs, ok: ArrayLike, attrs: dict[str, Any]) -> xr.Dataset:
    """Dataset of the recorded ``FlightOutputs`` at the rows where ``ok`` holds."""
    keep = np.asarray(ok, dtype=bool)
    t = np.asarray(times)[keep]
    data_vars: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, str]]] = {}
    for fname, vname, units, factor, long_name in SCALARS:
        data_vars[vname] = (
            ("time",),
            np.asarray(getattr(meas, fname))[keep] * factor,
            {"units": units, "long_name": long_name},
        )
    for fname, vname, units, factor, long_name, dim in VECTORS:
        data_vars[vname] = (
            ("time", dim),
            np.asarray(getattr(meas, fname))[keep] * factor,
            {"units": units, "long_name": long_name},
        )
    coords: dict[str, tuple[Any, ...]] = {"time": ("time", t, {"units": "s", "long_name": "time"})}
    for dim, labels in LABELS.items():
        coords[dim] = (dim, labels)
    import xarray as xr

    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


_TO_EDGE = {"rad": ("deg", R2D), "rad/s": ("deg/s", R2D), "rad/s2": ("deg/s2", R2D)}


def record_diagnostics(
    ds: xr.Dataset,
    info: Mapping[str, ArrayLike],
    keep: np.ndarray,
    declared: Mapping[str, tuple[tuple[str, ...], str, str]],
) -> None:
    """Add a controller's diagnostics to ``ds``, one variable per ``info`` key (the
    simulation's own ``command`` and ``error`` are already there).

    ``declared``: the controller's ``DIAGNOSTICS``, ``key -> (dims after time, SI unit,
    long name)``; angles are converted to degrees here, at the edge. An undeclared key
    is recorded as it is, with generic dimension names and no unit. A key that names a
    variable already recorded (backstepping's virtual rate ``alpha`` and the angle of
    attack) is recorded as ``diagnostic_<key>``: the flight's own variable is kept."""
    for key, value in info.items():
        if key in ("command", "error"):
            continue
        name = f"diagnostic_{key}" if key in ds else key
        arr = np.asarray(value)[keep]
        dims, unit, long_name = declared.get(key, (tuple(f"{key}_dim{i}" for i in range(arr.ndim - 1)), "", key))
        if len(dims) != arr.ndim - 1:
            raise ValueError(f"controller diagnostic {key!r}: declared dims {dims} do not fit shape {arr.shape[1:]}")
        edge_unit, scale = _TO_EDGE.get(unit, (unit, 1.0))
        ds[name] = (("time", *dims), arr * scale if scale != 1.0 else arr, {"units": edge_unit, "long_name": long_name})


def result_of(loop: ClosedLoop, records: Records) -> SimulationResult:
    """The ``SimulationResult`` of a run of ``loop`` (``rlvsim.sim.closed_loop``): the
    recorded flight outputs at the valid samples, the attitude, the command and the
    tracking error (for a controller that tracks a reference), the commanded deflection,
    the throttle (a vehicle with propulsion), the controller's diagnostics; degrees at
    this edge, a ``units`` attribute on every variable."""
    from rlvsim.sim.integrators import NAME as INTEGRATOR

    m = loop.meta
    if m is None:
        raise ValueError("result_of: the loop has no RunMeta (pass the loop from prepare, not one stripped of it)")
    # xarray is made ready here, before the records are read: a run is dispatched
    # asynchronously, so a first call does this while the run computes. Importing xarray
    # takes 0.4 s, and its first variable 0.4 s more (it looks for dask, pint and other
    # array libraries, and imports those it finds)
    import xarray as xr

    xr.Variable(("time",), np.zeros(1))

    status = Status(int(records.status))
    t_fail = None if status == Status.COMPLETED else float(records.t_fail)
    act = loop.plant.vehicle.actuators
    attrs = {
        "scenario": m.scenario,
        "vehicle": m.vehicle,
        "controller": m.controller,
        "earth_model": m.earth_model,
        "status": status.name,
        "status_description": status.description,
        "integrator": INTEGRATOR,
        "step_s": m.step_s,
        "precision": loop.spec.precision,
    }
    if m.duration_s is not None:
        attrs["duration_s"] = m.duration_s
    closed = m.sample_rate_hz is not None
    if closed:
        attrs.update(
            {
                "sample_rate_hz": m.sample_rate_hz,
                "deflection_limit_deg": float(np.degrees(np.max(np.asarray(act.position_limit)))),
                "deflection_limits_deg": [float(v) for v in np.degrees(np.asarray(act.position_limit))],
                "deflection_rate_limits_deg_s": [float(v) for v in np.degrees(np.asarray(act.rate_limit))],
                "n_regularised_inverse": int(getattr(records.controller_state, "n_regularised", 0)),
            }
        )
    attrs.update(dict(m.attrs))
    if t_fail is not None:
        attrs["t_fail_s"] = t_fail
    meas, u, info = records.outputs, records.plant_input, records.info
    ds = flight_dataset(np.asarray(records.time), meas, records.valid, attrs)
    if closed:
        keep = np.asarray(records.valid, dtype=bool)
        att = np.stack([np.asarray(meas.roll), np.asarray(meas.pitch), np.asarray(meas.yaw)], axis=-1)[keep] * R2D
        ds["attitude"] = (("time", "channel"), att, {"units": "deg", "long_name": "roll, pitch, yaw angles"})
        if m.tracks_reference and "command" in info:
            ds["command"] = (
                ("time", "channel"),
                np.asarray(info["command"])[keep] * R2D,
                {"units": "deg", "long_name": "attitude command"},
            )
            ds["error"] = (
                ("time", "channel"),
                np.asarray(info["error"])[keep] * R2D,
                {"units": "deg", "long_name": "tracking error, command - attitude"},
            )
        ds["deflection_command"] = (
            ("time", "surface"),
            np.asarray(u.deflection_command)[keep] * R2D,
            {"units": "deg", "long_name": "commanded deflection"},
        )
        if m.has_throttle:
            ds["throttle"] = (("time",), np.asarray(u.throttle)[keep], {"units": "1", "long_name": "throttle command"})
        declared = {k: (dims, unit, long_name) for k, dims, unit, long_name in m.diagnostics}
        record_diagnostics(ds, info, keep, declared)
    if getattr(loop, "realism", None) is not None and records.realism:
        record_diagnostics(ds, records.realism, np.asarray(records.valid, dtype=bool), loop.realism.record_names())
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=m.scenario, controller=m.controller)
