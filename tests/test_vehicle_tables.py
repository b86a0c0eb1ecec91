"""Vehicles with tables written in TOML (``[aerodynamic_tables]``, ``[propulsion_tables]``;
rlvsim.vehicle.tables): the interpolation against SciPy's ``RegularGridInterpolator``, the
paper's linear RLV rewritten as tables against the linear model (loads and trim), a thrust
table, and the refusals of bad tables with the file and the field named."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator
from toml_writer import dumps

from rlvsim.config import InputError, load_toml
from rlvsim.dynamics.rigid_body import aerodynamics
from rlvsim.vehicle.model import load_vehicle, resolve_vehicle_path
from rlvsim.vehicle.tables import AERO_AXES, AERO_OUTPUTS, AeroTablesSection, compile_tables

D2R = math.pi / 180.0


def _linear_rlv_as_tables(path):
    """rlv_mao2019 with its derivatives written as tables: CL(alpha) and CD(alpha) on two
    breakpoints extended linearly, Cm(alpha, elevator) on a 3 x 3 grid (a plane, so the
    bilinear table is exact), the rest as constant terms times an input."""
    data = load_toml(resolve_vehicle_path("rlv_mao2019"))
    a = {
        k: v["value"] * (1.0 if v["unit"] in ("1", "1/rad") else 180.0 / math.pi)
        for k, v in data.pop("aerodynamics").items()
    }  # per rad
    alpha_bp = [-10.0, 40.0]  # deg
    de_bp = [-20.0, 0.0, 20.0]

    def const(name, times):  # the control derivatives per degree, the others per radian
        if times in ("aileron", "elevator", "rudder"):
            return {"value": a[name] * D2R, "unit": "1/deg", "times": times}
        return {"value": a[name], "unit": "1/rad", "times": times}

    data["vehicle"]["name"] = "rlv_tables"
    data["aerodynamic_tables"] = {
        "force_axes": "wind",
        "extrapolate": "linear",
        "breakpoints": {"alpha": {"value": alpha_bp, "unit": "deg"}, "elevator": {"value": de_bp, "unit": "deg"}},
        "CL": [
            {"over": ["alpha"], "value": [a["CL0"] + a["CL_alpha"] * x * D2R for x in alpha_bp], "unit": "1"},
            const("CL_de", "elevator"),
        ],
        "CD": [
            {"over": ["alpha"], "value": [a["CD0"] + a["CD_alpha"] * x * D2R for x in alpha_bp], "unit": "1"},
            const("CD_beta", "beta"),
            const("CD_de", "elevator"),
        ],
        "CY": [const("CY_beta", "beta"), const("CY_dr", "rudder")],
        "Cl": [
            const("Cl_beta", "beta"),
            const("Cl_da", "aileron"),
            const("Cl_dr", "rudder"),
            {"value": a["Cl_r"], "unit": "1", "times": "r_hat"},
        ],
        "Cm": [
            {
                "over": ["alpha", "elevator"],
                "unit": "1",
                "value": [[a["Cm0"] + a["Cm_alpha"] * x * D2R + a["Cm_de"] * y * D2R for y in de_bp] for x in alpha_bp],
            },
            const("Cm_beta", "beta"),
            {"value": a["Cm_q"], "unit": "1", "times": "q_hat"},
        ],
        "Cn": [
            const("Cn_beta", "beta"),
            const("Cn_da", "aileron"),
            const("Cn_dr", "rudder"),
            {"value": a["Cn_p"], "unit": "1", "times": "p_hat"},
        ],
    }
    path.write_text(dumps(data))
    return path


@pytest.fixture(scope="module")
def table_rlv(tmp_path_factory):
    return _linear_rlv_as_tables(tmp_path_factory.mktemp("veh") / "rlv_tables.toml")


def test_interpolation_matches_scipy():
    """A 3-D table over Mach, alpha and elevator, random values: inside the grid and beyond
    it, held (``extrapolate = "hold"``, SciPy at the clipped point) and extended
    (``"linear"``, SciPy with ``fill_value=None``), to 1e-12; and differentiable."""
    rng = np.random.default_rng(3)
    mach, alpha, de = [0.5, 1.2, 3.0, 8.0], [-5.0, 0.0, 10.0, 20.0, 35.0], [-20.0, 0.0, 20.0]
    values = rng.normal(size=(4, 5, 3))
    grid = (np.array(mach), np.array(alpha) * D2R, np.array(de) * D2R)
    pts = np.column_stack(
        [rng.uniform(0.0, 10.0, 200), rng.uniform(-10, 45, 200) * D2R, rng.uniform(-25, 25, 200) * D2R]
    )
    for extrapolate in ("hold", "linear"):
        sec = AeroTablesSection.model_validate(
            {
                "extrapolate": extrapolate,
                "breakpoints": {
                    "mach": {"value": mach, "unit": "1"},
                    "alpha": {"value": alpha, "unit": "deg"},
                    "elevator": {"value": de, "unit": "deg"},
                },
                "Cm": [{"over": ["mach", "alpha", "elevator"], "value": values.tolist(), "unit": "1"}],
            }
        )
        tables = compile_tables(sec, AERO_AXES, {k: "dimensionless" for k in AERO_OUTPUTS})

        # tables bound per iteration; the cm left after the loop is the last one ("linear")
        def cm(p, tables=tables):
            return tables.evaluate({"mach": p[0], "alpha": p[1], "elevator": p[2]})["Cm"]

        ours = np.array([float(cm(jnp.asarray(p))) for p in pts])
        if extrapolate == "hold":
            clipped = np.clip(pts, [g[0] for g in grid], [g[-1] for g in grid])
            ref = RegularGridInterpolator(grid, values)(clipped)
        else:
            ref = RegularGridInterpolator(grid, values, bounds_error=False, fill_value=None)(pts)
        np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-12)
    # the slope along alpha inside a cell, by JAX, against the cell's own difference
    g = jax.grad(cm)(jnp.asarray([1.0, 5.0 * D2R, 10.0 * D2R]))
    w = 0.5  # elevator 10 deg: half way between 0 and 20
    m = (1.0 - 0.5) / (1.2 - 0.5)
    corners = lambda j: (
        (1 - m) * ((1 - w) * values[0, j, 1] + w * values[0, j, 2])
        + m * ((1 - w) * values[1, j, 1] + w * values[1, j, 2])
    )
    assert float(g[1]) == pytest.approx((corners(2) - corners(1)) / (10.0 * D2R), rel=1e-12)


def test_linear_rlv_as_tables_gives_the_linear_loads(table_rlv):
    """The paper's RLV written as tables (wind-axis forces) gives the linear model's force
    and moment at random states to 1e-12, beyond the tables' alpha range too."""
    lin, tab = load_vehicle("rlv_mao2019"), load_vehicle(table_rlv)
    assert type(tab.aero).__name__ == "TomlTableAero" and tab.propulsion is None
    rng = np.random.default_rng(7)
    for _ in range(20):
        v = np.array([rng.uniform(1000, 5000), rng.uniform(-200, 200), rng.uniform(0, 3000)])
        w = rng.normal(scale=0.2, size=3)
        d = rng.uniform(-20, 20, 3) * D2R
        f1, m1, a1, b1 = aerodynamics(lin.aero, jnp.asarray(v), jnp.asarray(w), 2.0e4, jnp.asarray(d))
        f2, m2, a2, b2 = aerodynamics(
            tab.aero, jnp.asarray(v), jnp.asarray(w), 2.0e4, jnp.asarray(d), mach=8.0, altitude=3.0e4
        )
        np.testing.assert_allclose(f2, f1, rtol=1e-12, atol=1e-9 * float(np.abs(f1).max()))
        np.testing.assert_allclose(m2, m1, rtol=1e-12, atol=1e-9 * float(np.abs(m1).max()))
        assert float(a2) == float(a1) and float(b2) == float(b1)


def test_linear_rlv_as_tables_trims_alike(table_rlv, tmp_path):
    """The paper's case 2 with the table vehicle trims at the linear vehicle's elevator
    (mode forces: alpha and elevator free), to 1e-10 rad."""
    from rlvsim.scenario import resolve_scenario_path, scenario_from_dict
    from rlvsim.sim.trim import trim

    data = load_toml(resolve_scenario_path("case2"))
    ref = trim(scenario_from_dict(data), mode="forces")
    data["scenario"]["vehicle"] = str(table_rlv)
    tp = trim(scenario_from_dict(data, base_dir=tmp_path), mode="forces")
    assert tp.alpha == pytest.approx(ref.alpha, abs=1e-10)
    assert tp.controls["elevator"] == pytest.approx(ref.controls["elevator"], abs=1e-10)


def test_thrust_table(table_rlv, tmp_path):
    """``[propulsion_tables]``: thrust over throttle and altitude (lbf, ft), converted to
    N; the vehicle gains a throttle, held at the end value beyond the table."""
    data = load_toml(table_rlv)
    data["propulsion_tables"] = {
        "breakpoints": {
            "throttle": {"value": [0.0, 1.0], "unit": "1"},
            "altitude": {"value": [0.0, 100000.0], "unit": "ft"},
        },
        "force_x": [{"over": ["throttle", "altitude"], "value": [[0.0, 0.0], [20000.0, 10000.0]], "unit": "lbf"}],
    }
    path = tmp_path / "rlv_thrust.toml"
    path.write_text(dumps(data))
    veh = load_vehicle(path)
    force, moment = veh.propulsion.loads(0.5, 50000.0 * 0.3048, 2.0)
    assert float(force[0]) == pytest.approx(0.5 * 15000.0 * 4.4482216152605, rel=1e-12)
    assert float(force[1]) == 0.0 and float(np.abs(moment).max()) == 0.0
    assert float(veh.propulsion.loads(0.5, 2.0e5 * 0.3048, 2.0)[0][0]) == pytest.approx(0.5 * 10000 * 4.4482216152605)


@pytest.mark.parametrize(
    "edit, field, words",
    [
        (lambda t: t["Cm"][0].update(value=[[0.0, 1.0]]), "aerodynamic_tables", "shape (1, 2) differs"),
        (lambda t: t["breakpoints"]["alpha"].update(unit="m"), "aerodynamic_tables", "is not a unit of angle"),
        (lambda t: t["breakpoints"]["alpha"].update(value=[40.0, -10.0]), "aerodynamic_tables", "strictly increasing"),
        (
            lambda t: t["breakpoints"].update(temperature={"value": [1.0], "unit": "1"}),
            "aerodynamic_tables",
            "not an input of the tables",
        ),
        (lambda t: t["Cm"][0].update(over=["alpha", "mach"]), "aerodynamic_tables", "'mach' has no breakpoints"),
        (lambda t: t["CY"][0].update(times="airspeed"), "aerodynamic_tables", "'airspeed' is a velocity"),
        (lambda t: t["CY"][0].update(unit="1"), "aerodynamic_tables", "is not a unit of per_angle"),
        (lambda t: t.update(force_axes="body"), "aerodynamic_tables", "CD, CL: wind-axis coefficients"),
    ],
)
def test_bad_tables_are_refused(table_rlv, tmp_path, edit, field, words):
    data = load_toml(table_rlv)
    edit(data["aerodynamic_tables"])
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps(data))
    with pytest.raises(InputError) as err:
        load_vehicle(bad)
    msg = str(err.value)
    assert str(bad) in msg and field in msg and words in msg, msg


def test_tables_and_derivatives_are_exclusive(table_rlv, tmp_path):
    data = load_toml(table_rlv)
    data["aerodynamics"] = {"Cm0": {"value": 0.1, "unit": "1"}}
    bad = tmp_path / "both.toml"
    bad.write_text(dumps(data))
    with pytest.raises(InputError, match="not allowed with \\[aerodynamic_tables\\]"):
        load_vehicle(bad)


def test_model_based_controllers_see_the_table_vehicle_as_the_linear_one(table_rlv):
    """The attitude model of eq. (8)-(13) (f, g: what CAFHC, AFHC, NDI, SMC and
    backstepping design with) of a table vehicle: its moments at zero deflection and their
    deflection Jacobian by JAX; for the paper's RLV as tables, the linear model's f and g
    to 1e-12."""
    from rlvsim.dynamics.attitude_model import attitude_model
    from rlvsim.dynamics.initial import initial_state
    from rlvsim.dynamics.rigid_body import evaluate, plant_input
    from rlvsim.scenario import load_scenario

    sc = load_scenario("case2")
    lin, tab = load_vehicle("rlv_mao2019"), load_vehicle(table_rlv)
    p = sc.plant_params(perturbed=False)
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = initial_state(
            p.earth,
            p.wind,
            latitude=0.0,
            longitude=0.0,
            altitude=float(rng.uniform(2e4, 6e4)),
            roll=float(rng.uniform(-0.3, 0.3)),
            pitch=float(rng.uniform(0.0, 0.5)),
            yaw=float(rng.uniform(-1, 1)),
            airspeed=float(rng.uniform(1500, 5000)),
            alpha=float(rng.uniform(0.0, 0.5)),
            beta=float(rng.uniform(-0.05, 0.05)),
            body_rates=rng.normal(scale=0.05, size=3),
            deflection=np.zeros(3),
        )
        meas = evaluate(0.0, x, plant_input(), p)[1]
        f1, g1 = attitude_model(lin, meas)
        f2, g2 = attitude_model(tab, meas)
        np.testing.assert_allclose(f2, f1, rtol=1e-12, atol=1e-12 * float(np.abs(f1).max()))
        np.testing.assert_allclose(g2, g1, rtol=1e-12, atol=1e-12 * float(np.abs(g1).max()))


def test_linear_only_perturbations_refuse_a_table_vehicle(table_rlv, tmp_path):
    """``[plant.aero_factors]`` scales linear derivatives: with a table vehicle it is
    refused, naming the scenario and the field."""
    from rlvsim.scenario import resolve_scenario_path, scenario_from_dict

    data = load_toml(resolve_scenario_path("case2_aero_mismatch"))
    data["scenario"]["vehicle"] = str(table_rlv)
    sc = scenario_from_dict(data, base_dir=tmp_path, source="mismatch.toml")
    with pytest.raises(InputError, match="mismatch.toml: plant.aero_factors: .*table aerodynamics"):
        sc.plant_params()


def test_the_documented_example_is_valid():
    """The ``[aerodynamic_tables]`` example of docs/scenarios.md validates as written."""
    import tomllib
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "scenarios.md").read_text()
    start = text.index("```toml\n[aerodynamic_tables]") + len("```toml\n")
    sec = AeroTablesSection.model_validate(tomllib.loads(text[start : text.index("```", start)])["aerodynamic_tables"])
    assert sec.force_axes == "wind" and len(sec.Cm) == 3 and sec.Cm[1].times == "elevator"


def _with_mass_tables(table_rlv, tmp_path, fuel=0.5, edit=None):
    """The table RLV with its mass properties from ``[mass_tables]`` over a fuel fraction
    (7000..8000 kg, inertia +-10 %: the file's values at fuel 0.5) and the CM station."""
    data = load_toml(table_rlv)
    mp = data.pop("mass_properties")
    J = {k: mp[k]["value"] for k in ("Jxx", "Jyy", "Jzz", "Jxz")}
    data["mass_tables"] = {
        "inputs": {"fuel": {"value": fuel, "unit": "1"}, "station": {"value": 10.0, "unit": "ft"}},
        "breakpoints": {"fuel": {"value": [0.0, 1.0], "unit": "1"}, "station": {"value": [0.0, 20.0], "unit": "ft"}},
        "mass": [{"over": ["fuel"], "value": [7000.0, 8000.0], "unit": "kg"}],
        **{
            k: [{"over": ["fuel", "station"], "value": [[0.9 * v, 0.9 * v], [1.1 * v, 1.1 * v]], "unit": "kg*m2"}]
            for k, v in J.items()
        },
    }
    if edit is not None:
        edit(data)
    path = tmp_path / f"rlv_mass_{fuel}.toml"
    path.write_text(dumps(data))
    return path


def test_mass_properties_from_tables(table_rlv, tmp_path):
    """``[mass_tables]``: mass and inertia over inputs the file names (a fuel fraction, a
    station in ft), evaluated at the given inputs: the file's values at fuel 0.5, the
    interpolated ones elsewhere."""
    ref = load_vehicle("rlv_mao2019")
    half = load_vehicle(_with_mass_tables(table_rlv, tmp_path))
    assert float(half.mass.mass) == pytest.approx(float(ref.mass.mass), rel=1e-12)
    np.testing.assert_allclose(half.mass.inertia, ref.mass.inertia, rtol=1e-12)
    empty = load_vehicle(_with_mass_tables(table_rlv, tmp_path, fuel=0.0))
    assert float(empty.mass.mass) == pytest.approx(7000.0) and float(empty.mass.inertia[0, 0]) == pytest.approx(
        0.9 * 885.0
    )


@pytest.mark.parametrize(
    "edit, words",
    [
        (
            lambda d: d.update(
                mass_properties={
                    k: {"value": 1.0, "unit": u}
                    for k, u in (("mass", "kg"), ("Jxx", "kg*m2"), ("Jyy", "kg*m2"), ("Jzz", "kg*m2"))
                }
            ),
            "given by [mass_properties] and",
        ),
        (lambda d: d["mass_tables"]["inputs"].pop("station"), "breakpoints.station: not an input"),
        (lambda d: d["mass_tables"].pop("Jyy"), "Jyy: required"),
        (lambda d: d["mass_tables"]["inputs"]["station"].update(unit="kg"), "is not a unit of mass"),
        (lambda d: d["mass_tables"]["mass"][0].update(value=[-10.0, -5.0]), "mass_tables.mass: -7.5 kg"),
    ],
)
def test_bad_mass_tables_are_refused(table_rlv, tmp_path, edit, words):
    with pytest.raises(InputError) as err:
        load_vehicle(_with_mass_tables(table_rlv, tmp_path, edit=edit))
    assert words in str(err.value) and "rlv_mass_0.5.toml" in str(err.value), str(err.value)


def test_moments_are_moved_from_the_reference_point_to_the_cm(table_rlv, tmp_path):
    """``moment_reference`` 1 m ahead of the CM and a lift-only table (CL = 1, wind axes,
    alpha = 0): the lift ahead of the CM pitches the nose up by lift x 1 m."""
    data = load_toml(table_rlv)
    data["aerodynamic_tables"] = {
        "force_axes": "wind",
        "moment_reference": {"value": [1.0, 0.0, 0.0], "unit": "m"},
        "CL": [{"value": 1.0, "unit": "1"}],
    }
    path = tmp_path / "lift_ahead.toml"
    path.write_text(dumps(data))
    veh = load_vehicle(path)
    qbar = 1.0e4
    force, moment, alpha, _ = aerodynamics(veh.aero, jnp.asarray([100.0, 0.0, 0.0]), jnp.zeros(3), qbar, jnp.zeros(3))
    lift = qbar * 4.17
    np.testing.assert_allclose(force, [0.0, 0.0, -lift], atol=1e-9)
    np.testing.assert_allclose(moment, [0.0, lift * 1.0, 0.0], atol=1e-9)


def test_tables_on_the_same_axes_are_looked_up_together():
    """The winged cone's 31 terms lie on 4 sets of axes: each set's segments are found once
    (one comparison against the breakpoints per axis and set, not per term), and every
    output is exactly the sum of its terms looked up one by one."""
    from rlvsim.vehicle.daveml.interp import lookup

    tables = load_vehicle("winged_cone").aero.tables
    terms = [t for ts in tables.outputs.values() for t in ts if t.over]
    sets = {(t.axes, t.inputs) for t in terms}
    assert (len(terms), len(sets)) == (31, 4)
    multipliers = {t.times for ts in tables.outputs.values() for t in ts if t.times}
    names = sorted({n for t in terms for n in t.inputs} | multipliers)
    rng = np.random.default_rng(3)
    inputs = {n: jnp.asarray(rng.uniform(0.05, 0.2)) for n in names}
    inputs |= {"mach": jnp.asarray(7.3), "alpha": jnp.asarray(math.radians(4.2))}

    jaxpr = jax.make_jaxpr(tables.evaluate)(inputs)
    comparisons = sum(1 for e in jaxpr.jaxpr.eqns if e.primitive.name == "ge")
    assert comparisons == sum(len(axes) for axes, _ in sets)

    got = tables.evaluate(inputs)
    for out, ts in tables.outputs.items():
        total = jnp.zeros(())
        for t in ts:
            v = lookup(t.data, t.axes, [inputs[n] for n in t.inputs]) if t.over else jnp.asarray(t.data)
            total = total + (v if t.times is None else v * inputs[t.times])
        assert float(got[out]) == float(total), out
