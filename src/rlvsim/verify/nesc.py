"""Fly the NESC check cases 1-16 and compare them with the NASA tools.

Each case is a shipped scenario (``rlvsim/verify/cases/nesc_case_NN.toml``, the F-16
cases ``nesc_case_11.toml`` ... ``nesc_case_13p1.toml`` ...; they fly the DAVE-ML
controller of their ``[daveml_controller]`` section, trimmed first); its
history is converted to the NESC column names and US customary units
(:func:`nesc_columns`) and compared with the median of the NASA tools
(:mod:`rlvsim.verify.reference`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from rlvsim.config import load_toml
from rlvsim.scenario import resolve_scenario_path, scenario_from_dict
from rlvsim.units import FT, KNOT, LBF, RANKINE, SLUG
from rlvsim.verify.reference import VariableComparison, case_id, case_key, compare_to_reference

#: The variables the verification asserts (the issue's list); the others in
#: ``NESC_VARIABLES`` are compared and reported for information.
ASSERTED_VARIABLES: tuple[str, ...] = (
    "altitudeMsl_ft",
    "latitude_deg",
    "longitude_deg",
    "feVelocity_ft_s_X",
    "feVelocity_ft_s_Y",
    "feVelocity_ft_s_Z",
    "eulerAngle_deg_Yaw",
    "eulerAngle_deg_Pitch",
    "eulerAngle_deg_Roll",
    "bodyAngularRateWrtEi_deg_s_Roll",
    "bodyAngularRateWrtEi_deg_s_Pitch",
    "bodyAngularRateWrtEi_deg_s_Yaw",
    "localGravity_ft_s2",
    "airDensity_slug_ft3",
    "speedOfSound_ft_s",
    "mach",
    "dynamicPressure_lbf_ft2",
)


def case_name(case) -> str:
    """``nesc_case_09``, ``nesc_case_13p1``, ... (ValueError naming the allowed ids)."""
    return f"nesc_case_{case_key(case)}"


def nesc_columns(ds: xr.Dataset) -> pd.DataFrame:
    """Our history in the NESC check cases' column names and units, indexed by time (s)."""
    v = ds.velocity_ned.values / FT
    pos = ds.position_ecef.values / FT
    rates = ds.body_rate.values
    force = ds.aero_force_body.values / LBF
    moment = ds.aero_moment_body.values / (LBF * FT)
    cols = {
        "altitudeMsl_ft": ds.altitude.values / FT,
        "latitude_deg": ds.latitude.values,
        "longitude_deg": ds.longitude.values,
        "gePosition_ft_X": pos[:, 0],
        "gePosition_ft_Y": pos[:, 1],
        "gePosition_ft_Z": pos[:, 2],
        "feVelocity_ft_s_X": v[:, 0],
        "feVelocity_ft_s_Y": v[:, 1],
        "feVelocity_ft_s_Z": v[:, 2],
        "eulerAngle_deg_Yaw": ds["yaw"].values,
        "eulerAngle_deg_Pitch": ds["pitch"].values,
        "eulerAngle_deg_Roll": ds["roll"].values,
        "bodyAngularRateWrtEi_deg_s_Roll": rates[:, 0],
        "bodyAngularRateWrtEi_deg_s_Pitch": rates[:, 1],
        "bodyAngularRateWrtEi_deg_s_Yaw": rates[:, 2],
        "localGravity_ft_s2": ds.local_gravity.values / FT,
        "airDensity_slug_ft3": ds.air_density.values / (SLUG / FT**3),
        "speedOfSound_ft_s": ds.speed_of_sound.values / FT,
        "ambientPressure_lbf_ft2": ds.air_pressure.values / (LBF / FT**2),
        "ambientTemperature_dgR": ds.air_temperature.values / RANKINE,
        "mach": ds.mach.values,
        "dynamicPressure_lbf_ft2": ds.dynamic_pressure.values / (LBF / FT**2),
        "trueAirspeed_nmi_h": ds.true_airspeed.values / KNOT,
        "aero_bodyForce_lbf_X": force[:, 0],
        "aero_bodyForce_lbf_Y": force[:, 1],
        "aero_bodyForce_lbf_Z": force[:, 2],
        "aero_bodyMoment_ftlbf_L": moment[:, 0],
        "aero_bodyMoment_ftlbf_M": moment[:, 1],
        "aero_bodyMoment_ftlbf_N": moment[:, 2],
    }
    frame = pd.DataFrame(cols, index=pd.Index(np.round(ds.time.values, 9), name="time"))
    return frame


#: The trim of each F-16 case flown in this process: case id -> (pitch rad, throttle, stick, residual)
TRIMS: dict = {}
#: output intervals per compiled chunk of an F-16 case: one compiled loop serves every
#: duration (the cases fly 20 to 180 s)
CHUNK_BLOCKS = 100


#: How the body rates are fed to the aerodynamic model, the values of ``[simulation]
#: aerodynamic_rates``: ``"air_mass"`` (rlvsim's default: relative to the air mass, i.e.
#: the Earth in still air; NASA's tools 04 and 05 do the same, their start loads show it,
#: tests/test_nesc_f16_reference.py) or ``"ned"`` (relative to local NED, the convention
#: issue 17 attributed to the NASA tools; the two differ by the transport rate,
#: 0.03 rad/s near the pole of case 15; docs/verification.md, "Rate conventions in case
#: 15"). The F-16's control laws are fed the rates relative to the Earth in both
#: (``[controllers.daveml] body_rates``).
RATE_CONVENTIONS = ("air_mass", "ned")


def case_scenario(case, rates: str = "air_mass"):
    """The shipped scenario of NESC case ``case``; ``rates="ned"`` feeds the aerodynamic
    model the body rates relative to local NED (``[simulation] aerodynamic_rates``)."""
    if rates not in RATE_CONVENTIONS:
        raise ValueError(f"rates: {rates!r}; allowed: {', '.join(RATE_CONVENTIONS)}")
    path = resolve_scenario_path(case_name(case))
    data = load_toml(path)
    if rates != "air_mass":
        data["simulation"] = {**data["simulation"], "aerodynamic_rates": rates}
    return scenario_from_dict(data, base_dir=path.parent, source=str(path))


def run_case(case, rates: str = "air_mass") -> pd.DataFrame:
    """Fly NESC case ``case`` and return its NESC-format history: through the one closed
    loop, with the case's DAVE-ML controller (``[controllers.daveml]``) in chunks, or open
    loop. ``rates``: the convention of the body rates fed to the aerodynamics and the
    control laws (``RATE_CONVENTIONS``)."""
    from rlvsim.sim.closed_loop import run
    from rlvsim.sim.prepare import prepare
    from rlvsim.sim.result import result_of

    scenario = case_scenario(case, rates)
    if scenario.controller_section("daveml") is not None:
        loop = prepare(scenario, "daveml", chunk_blocks=CHUNK_BLOCKS)
        assert loop.meta is not None  # prepare describes the run
        attrs = dict(loop.meta.attrs)
        if "trim_pitch_deg" in attrs:
            TRIMS[case_id(case)] = (
                math.radians(attrs["trim_pitch_deg"]),
                attrs["trim_throttle_trim"],
                attrs["trim_long_stick_trim"],
                attrs["trim_residual_max"],
            )
    else:
        loop = prepare(scenario, "none")
    result = result_of(loop, run(loop))
    if not result.completed:
        raise RuntimeError(f"NESC case {case}: {result.status.description} at t = {result.t_fail} s")
    return nesc_columns(result.dataset)


def write_case_csv(frame: pd.DataFrame, case, out_dir: str | Path) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{case_name(case)}.csv"
    frame.reset_index().to_csv(path, index=False, float_format="%.12g")
    return path


def verify_case(case, out_dir: str | Path | None = None, rates: str = "air_mass") -> list[VariableComparison]:
    frame = run_case(case, rates)
    if out_dir is not None:
        write_case_csv(frame, case, out_dir)
    return compare_to_reference(case, frame)


#: Verified variables of the F-16 cases that lie outside the tools' spread around the
#: median, with the tool rlvsim sides with and why (docs/verification.md, "F-16
#: cases"). ``sides_with`` checks the claim on every run: rlvsim is nearer that tool
#: than any other tool is.
SIDES_WITH: dict[tuple[str, str], tuple[str, str]] = {
    **{
        (c, "dynamicPressure_lbf_ft2"): (
            "05",
            "only tools 04 and 05 write it, so the median is their mean and the spread half their gap; "
            "rlvsim computes qbar = rho V^2 / 2 from US76 and the true airspeed, as tool 05 does (its column "
            "equals rho V^2 / 2 of its own density and airspeed columns); tool 04's does not (at t = 0 it "
            "is 0.014 psf above rho V^2 / 2 of its own density and the start speed)",
        )
        for c in ("11", "12", "13p1", "13p2", "13p3", "13p4")
    },
}


def sides_with(case, frame: pd.DataFrame, variable: str, tool: str) -> tuple[float, float]:
    """(max |rlvsim - tool|, min over the other tools of max |other - tool|) over the
    case's compared times; rlvsim sides with ``tool`` when the first is the smaller."""
    from rlvsim.verify.reference import ANGLE_VARIABLES, load_reference, wrap_deg

    refs = load_reference(case)
    t = refs[tool].index
    base = refs[tool][variable]

    def dev(x):
        d = x.reindex(t) - base
        return float(np.nanmax(np.abs(wrap_deg(d) if variable in ANGLE_VARIABLES else d)))

    others = [dev(f[variable]) for k, f in refs.items() if k != tool and variable in f.columns]
    return dev(frame[variable]), min(others)
