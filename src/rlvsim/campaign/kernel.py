"""The batched campaign kernel: draws in, a chunk of closed-loop runs, metrics out.

``CampaignKernel(campaign, controller)`` compiles one function, ``jit(vmap(run))``,
whose per-run part applies a run's draws to the base scenario's inputs
(``RunInputs``), builds its initial state, flies the closed loop with the engine's
``run_loop`` and returns the records the metrics need. It also returns the value
each dispersed parameter actually had in the PyTrees the run flew (``applied``),
so a store shows what every run used, not only what was drawn.

Batches are padded to at least ``MIN_LANES`` runs (copies of the first): XLA
compiles a batch of one differently (to within 1e-17), and with the padding every
run's numbers are bit-identical whatever the chunk size and whichever lane it is in.
Metrics are computed from the records in NumPy (``chunk_metrics``), with the
definitions of ``rlvsim.analysis.metrics.run_metrics``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from rlvsim._pytree import replace
from rlvsim.campaign.spec import Campaign
from rlvsim.campaign.targets import TARGETS, InitialConditions, RunInputs
from rlvsim.dynamics.initial import initial_state
from rlvsim.dynamics.rigid_body import ActuatorFaults, AttitudeChannelPerturbation, evaluate, plant_input
from rlvsim.sim.engine import run_loop
from rlvsim.vehicle.model import SURFACES

MIN_LANES = 4
R2D = 180.0 / math.pi
LIMIT_TOLERANCE_DEG = 1e-6


def initial_conditions(scenario) -> InitialConditions:
    i = scenario.spec.initial
    if i.mach is not None:
        kind, speed = "mach", i.mach
    elif i.airspeed is not None:
        kind, speed = "airspeed", i.airspeed
    elif i.velocity_ned is not None:
        kind, speed = "velocity_ned", 0.0
    else:
        kind, speed = "rest", 0.0
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    return InitialConditions(
        latitude=f(i.latitude), longitude=f(i.longitude), altitude=f(i.altitude), roll=f(i.roll),
        pitch=f(i.pitch), yaw=f(i.yaw), speed=f(speed),
        velocity_ned=f(i.velocity_ned if i.velocity_ned is not None else (0.0, 0.0, 0.0)),
        alpha=f(i.alpha), beta=f(i.beta), body_rates=f(i.body_rates), deflection=f(i.deflections),
        speed_kind=kind, body_rates_relative_to=i.body_rates_relative_to)


def state_of(earth, wind, ic: InitialConditions):
    """The ``PlantState`` of initial conditions (traceable: the campaign kernel builds it per run)."""
    speed = {"mach": {"mach": ic.speed}, "airspeed": {"airspeed": ic.speed},
             "velocity_ned": {"velocity_ned": ic.velocity_ned}, "rest": {}}[ic.speed_kind]
    return initial_state(earth, wind, latitude=ic.latitude, longitude=ic.longitude, altitude=ic.altitude,
                         roll=ic.roll, pitch=ic.pitch, yaw=ic.yaw, alpha=ic.alpha, beta=ic.beta,
                         body_rates=ic.body_rates, body_rates_relative_to=ic.body_rates_relative_to,
                         deflection=ic.deflection, **speed)


def base_inputs(scenario, with_perturbation: bool = False) -> RunInputs:
    """The nominal run inputs of a scenario; ``with_perturbation`` gives the plant a zero
    attitude-channel perturbation where the scenario has none (so it can be dispersed)."""
    p = scenario.plant_params(True)
    if with_perturbation and p.perturbation is None:
        z = jnp.zeros(3)
        p = replace(p, perturbation=AttitudeChannelPerturbation(f_scale=z, g_scale=z, d_bias=z, d_amplitude=z,
                                                                d_frequency=z))
    leaf = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    p = replace(p, density_scale=leaf(p.density_scale),
                vehicle=replace(p.vehicle, mass=replace(p.vehicle.mass, mass=leaf(p.vehicle.mass.mass)),
                                aero=jax.tree_util.tree_map(leaf, p.vehicle.aero)))
    return RunInputs(plant=p, initial=initial_conditions(scenario))


def _needs_perturbation(campaign: Campaign) -> bool:
    return any(d.spec is not None and d.spec.target.split(".")[0] in ("disturbance", "uncertainty")
               for d in campaign.draws)


def apply_draws(campaign: Campaign, base: RunInputs, values):
    """Run inputs with a run's draws ``values`` (SI, ``campaign.draw_names`` order) applied,
    and the applied values (same order). Traceable."""
    r = base
    applied = []
    index = {d.name: j for j, d in enumerate(campaign.draws)}
    for j, d in enumerate(campaign.draws):
        if d.spec is None:
            continue
        t = TARGETS[d.spec.target]
        nominal = t.get(r)
        v = values[j]
        mode = d.spec.mode
        new = nominal * (1.0 + v) if mode == "relative" else nominal + v if mode == "offset" else v + 0.0 * nominal
        r = t.set(r, new)
    if campaign.spec.fault:
        onset = [jnp.inf] * 3
        eff = [1.0] * 3
        stuck = [0.0] * 3
        for f in campaign.spec.fault:
            k = SURFACES.index(f.surface)
            active = values[index[f"fault.{f.surface}.active"]] > 0.5
            onset[k] = jnp.where(active, values[index[f"fault.{f.surface}.onset"]], jnp.inf)
            if f.kind == "stuck":
                stuck[k] = 1.0
            else:
                eff[k] = values[index[f"fault.{f.surface}.effectiveness"]]
        faults = ActuatorFaults(onset_time=jnp.stack([jnp.asarray(o, dtype=float) for o in onset]),
                                effectiveness=jnp.stack([jnp.asarray(e, dtype=float) for e in eff]),
                                stuck=jnp.asarray(stuck))
        r = replace(r, plant=replace(r.plant, faults=faults))
    for j, d in enumerate(campaign.draws):
        if d.spec is not None:
            applied.append(jnp.asarray(TARGETS[d.spec.target].get(r), dtype=float))
        else:
            _, surface, part = d.name.split(".")
            k = SURFACES.index(surface)
            f = r.plant.faults
            applied.append({"active": jnp.isfinite(f.onset_time[k]).astype(float), "onset": f.onset_time[k],
                            "effectiveness": f.effectiveness[k]}[part])
    return r, (jnp.stack(applied) if applied else jnp.zeros(0))


class CampaignKernel:
    """One controller's compiled batch function for a campaign."""

    def __init__(self, campaign: Campaign, controller: str):
        from rlvsim.control.setup import sensor_of
        from rlvsim.sim.run import closed_loop_spec, controller_params

        self.campaign = campaign
        self.controller_name = controller
        sc = campaign.scenario
        self.ctrl, self.cparams = controller_params(sc, controller)
        self.rparams = sc.reference_params()
        self.spec = closed_loop_spec(sc)
        self.base = base_inputs(sc, with_perturbation=_needs_perturbation(campaign))
        self.sensor, self.sparams = sensor_of(sc.spec.measurement, self.spec.dt_sample)
        # the plant's limits (a scenario's [plant.actuators] may differ from the vehicle file)
        self.deflection_limit_deg = float(np.degrees(np.max(np.asarray(
            self.base.plant.vehicle.actuators.position_limit))))
        self._fn = jax.jit(jax.vmap(self._one))

    def _one(self, values, run_index):
        r, applied = apply_draws(self.campaign, self.base, values)
        p = r.plant
        x0 = state_of(p.earth, p.wind, r.initial)
        _, meas0 = evaluate(0.0, x0, plant_input(), p)
        c0 = self.ctrl.init(self.cparams, meas0)
        sparams = s0 = None
        if self.sensor is not None:
            sparams = replace(self.sparams, seed=self.sparams.seed + run_index)
            s0 = self.sensor.init(sparams, meas0)
        carry, recs = run_loop(p, x0, self.ctrl, self.cparams, c0, self.spec, sensor=self.sensor,
                               sparams=sparams, s0=s0, rparams=self.rparams)
        t, meas, _u, info, ok = recs
        n_reg = getattr(carry.c, "n_regularised", jnp.asarray(0))
        return {"status": carry.status, "t_fail": carry.t_fail, "n_regularised": n_reg, "t": t, "ok": ok,
                "error": info["error"], "deflection": meas.deflection,
                "attitude": jnp.stack([meas.roll, meas.pitch, meas.yaw], axis=-1), "command": info["command"],
                "applied": applied}

    def __call__(self, values_si: np.ndarray, run_indices: np.ndarray, pad_to: int = 0) -> dict:
        """Fly the runs whose draws are ``values_si`` (B, n_draws); NumPy records out.

        The batch is padded to ``max(B, pad_to, MIN_LANES)`` lanes (one compiled shape
        per campaign chunk size)."""
        values_si = np.asarray(values_si, dtype=float).reshape(len(run_indices), -1)
        n = len(run_indices)
        lanes = max(n, pad_to, MIN_LANES)
        idx = np.asarray(run_indices, dtype=np.int64)
        if lanes > n:  # pad with copies of the first run; their results are dropped
            values_si = np.concatenate([values_si, np.repeat(values_si[:1], lanes - n, axis=0)])
            idx = np.concatenate([idx, np.repeat(idx[:1], lanes - n)])
        out = self._fn(jnp.asarray(values_si), jnp.asarray(idx))
        out = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], out)
        out["t"] = out["t"][0]
        return out


@lru_cache(maxsize=8)
def _kernel_cached(payload_json: str, controller: str) -> CampaignKernel:
    import json

    from rlvsim.campaign.spec import campaign_from_payload

    return CampaignKernel(campaign_from_payload(json.loads(payload_json)), controller)


def kernel_for(payload_json: str, controller: str) -> CampaignKernel:
    """The process's kernel for a campaign payload (compiled once per process)."""
    return _kernel_cached(payload_json, controller)


def history_times(campaign: Campaign):
    """Times (s) of the stored histories, or None when the campaign stores metrics only."""
    from rlvsim.sim.run import closed_loop_spec

    hi = campaign.spec.output.history_interval
    if hi is None:
        return None
    spec = closed_loop_spec(campaign.scenario)
    times = np.arange(spec.n_blocks + 1) * (spec.save_every * spec.dt_sample)
    return times[::history_stride(campaign)]


def history_stride(campaign: Campaign) -> int:
    """Records per stored history sample."""
    hi = campaign.spec.output.history_interval
    return int(round(hi / campaign.scenario.spec.simulation.output_interval))


# ----------------------------------------------------------------------------- metrics

def _trapezoid_weights(t: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per-sample trapezoid weights (s) over each run's valid samples, (B, T)."""
    w = np.zeros(valid.shape)
    if t.size >= 2:
        dt = np.diff(t)[None, :]
        both = valid[:, 1:] & valid[:, :-1]
        w[:, :-1] += 0.5 * dt * both
        w[:, 1:] += 0.5 * dt * both
    return w


def chunk_metrics(records: dict, metrics_start: float, deflection_limit_deg: float) -> dict:
    """Per-run metrics of a chunk's records (as ``analysis.metrics.run_metrics``), degrees.

    ``max_abs_error_deg``, ``rms_error_deg`` (B, 3 channels) over valid samples with
    ``t >= metrics_start``; ``max_abs_deflection_deg``, ``time_at_limit_s`` (B, 3
    surfaces) over the whole run. NaN where a run has no sample in the window.
    """
    t = records["t"]
    ok = records["ok"].astype(bool)
    err = records["error"] * R2D
    defl = records["deflection"] * R2D
    finite_e = np.isfinite(err).all(axis=-1)
    finite_d = np.isfinite(defl).all(axis=-1)
    window = ok & finite_e & (t >= metrics_start - 1e-9 * max(1.0, abs(metrics_start)))[None, :]
    n = window.sum(axis=1)
    abs_e = np.where(window[..., None], np.abs(err), -np.inf)
    max_err = np.where(n[:, None] > 0, abs_e.max(axis=1), np.nan)
    w = _trapezoid_weights(t, window)
    tt = np.broadcast_to(t, window.shape)
    t_first = np.where(window, tt, np.inf).min(axis=1)
    t_last = np.where(window, tt, -np.inf).max(axis=1)
    span = t_last - t_first
    e2 = np.where(window[..., None], err * err, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms_trap = np.sqrt(np.einsum("bt,btc->bc", w, e2) / span[:, None])
        rms_mean = np.sqrt(e2.sum(axis=1) / np.maximum(n, 1)[:, None])
    rms = np.where((n > 1)[:, None] & (span > 0)[:, None], rms_trap, rms_mean)
    rms = np.where(n[:, None] > 0, rms, np.nan)
    valid_d = ok & finite_d
    abs_d = np.where(valid_d[..., None], np.abs(defl), -np.inf)
    max_defl = np.where(valid_d.any(axis=1)[:, None], abs_d.max(axis=1), np.nan)
    wd = _trapezoid_weights(t, valid_d)
    at_limit = valid_d[..., None] & (np.abs(np.where(valid_d[..., None], defl, 0.0))
                                     >= deflection_limit_deg - LIMIT_TOLERANCE_DEG)
    time_at_limit = np.einsum("bt,btc->bc", wd, at_limit.astype(float))
    return {"max_abs_error_deg": max_err, "rms_error_deg": rms, "max_abs_deflection_deg": max_defl,
            "time_at_limit_s": time_at_limit}


def success_of(campaign: Campaign, status: np.ndarray, metrics: dict) -> np.ndarray:
    """Whether each run meets the campaign's criteria (and completed)."""
    c = campaign.spec.criteria
    ok = status == 0
    checks = (("max_abs_error_deg", c.max_abs_error, R2D), ("rms_error_deg", c.max_rms_error, R2D),
              ("max_abs_deflection_deg", c.max_abs_deflection, R2D), ("time_at_limit_s", c.max_time_at_limit, 1.0))
    for key, limit, factor in checks:
        if limit is not None:
            v = metrics[key]
            ok &= np.all(np.isfinite(v) & (v <= limit * factor), axis=1)
    return ok
