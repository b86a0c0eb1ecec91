"""The batched campaign kernel: draws in, a chunk of closed-loop runs, metrics out.

``CampaignKernel(campaign, controller)`` prepares the campaign's scenario with the
controller once (``rlvsim.sim.prepare.prepare``: the same ``ClosedLoop`` that
``rlvsim.simulate`` flies, every controller hook honoured) and compiles one function,
``jit(vmap(run))``, whose per-run part applies a run's draws to the loop's numbers
(``RunInputs``: the plant and the initial condition), flies it with the one loop
(``rlvsim.sim.closed_loop.run``) and reduces the records to metrics on the device with
the one metrics implementation (``rlvsim.sim.metrics.run_metrics``). It also returns
the value each dispersed parameter actually had in the PyTrees the run flew
(``applied``), so a store shows what every run used, not only what was drawn.

A run whose initial condition is not dispersed starts from the prepared loop's state
(the scenario's, or the trim the controller asked for); one whose initial condition is
dispersed builds its state from the drawn conditions. A controller that trims its start
(``trim_request``) cannot have its initial condition dispersed: the trim holds it.

Batches of more than one run are padded to at least ``MIN_LANES`` runs (copies of the
first): XLA vectorises a batch across lanes, and its vectorised code rounds differently
from the code of one run (to within 1e-17 relative, measured on case 2); from
``MIN_LANES`` lanes on the code is the same whatever the width, so every run's numbers
are bit-identical whatever the chunk size (above one) and whichever lane it is in. A
campaign of chunk size 1 computes each run alone, with the very program that
``rlvsim.simulate`` compiles: its runs are bit-identical to ``simulate``'s
(``lanes_for``; tests/test_closed_loop.py).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from rlvsim._pytree import replace
from rlvsim.campaign.spec import Campaign
from rlvsim.campaign.targets import TARGETS, RunInputs, base_inputs  # noqa: F401  (base_inputs re-exported)
from rlvsim.dynamics.initial import state_of
from rlvsim.dynamics.rigid_body import ActuatorFaults
from rlvsim.sim.closed_loop import run
from rlvsim.sim.metrics import actuator_activity, run_metrics
from rlvsim.sim.precision import arithmetic, to_host, to_run
from rlvsim.vehicle.model import SURFACES

MIN_LANES = 4


def lanes_for(n: int, pad_to: int = 0) -> int:
    """The lanes a batch of ``n`` runs is computed in, padded for a store of chunks of
    ``pad_to``: one for a batch of one (the single run's program), else at least
    ``MIN_LANES`` (one vectorised program for every width)."""
    wanted = max(n, pad_to)
    return 1 if wanted <= 1 else max(wanted, MIN_LANES)


R2D = 180.0 / math.pi
#: the metrics a campaign store keeps per run
STORED_METRICS = (
    "max_abs_error_deg",
    "rms_error_deg",
    "max_abs_deflection_deg",
    "time_at_limit_s",
    "max_abs_deflection_command_deg",
    "time_command_beyond_limit_s",
    "total_variation_deg",
    "time_at_rate_limit_s",
)


def _needs_perturbation(campaign: Campaign) -> bool:
    return any(
        d.spec is not None and d.spec.target.split(".")[0] in ("disturbance", "uncertainty") for d in campaign.draws
    )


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
    daveml: dict[str, dict] = {}
    for j, d in enumerate(campaign.draws):
        if d.kind == "daveml":
            daveml.setdefault(d.params["part"], {})[d.params["var"]] = values[j]
    for part, pert in daveml.items():
        v = r.plant.vehicle
        if part == "aerodynamics":
            v = replace(v, aero=replace(v.aero, perturbations=pert))
        else:
            v = replace(v, propulsion=replace(v.propulsion, perturbations=pert))
        r = replace(r, plant=replace(r.plant, vehicle=v))
    if campaign.spec.fault:
        onset: list[ArrayLike] = [jnp.inf] * 3
        eff: list[ArrayLike] = [1.0] * 3
        stuck = [0.0] * 3
        for f in campaign.spec.fault:
            k = SURFACES.index(f.surface)
            active = values[index[f"fault.{f.surface}.active"]] > 0.5
            onset[k] = jnp.where(active, values[index[f"fault.{f.surface}.onset"]], jnp.inf)
            if f.kind == "stuck":
                stuck[k] = 1.0
            else:
                eff[k] = values[index[f"fault.{f.surface}.effectiveness"]]
        faults = ActuatorFaults(
            onset_time=jnp.stack([jnp.asarray(o, dtype=float) for o in onset]),
            effectiveness=jnp.stack([jnp.asarray(e, dtype=float) for e in eff]),
            stuck=jnp.asarray(stuck),
        )
        r = replace(r, plant=replace(r.plant, faults=faults))
    for d in campaign.draws:
        if d.spec is not None:
            applied.append(jnp.asarray(TARGETS[d.spec.target].get(r), dtype=float))
        elif d.kind == "daveml":  # the standard variate the model was evaluated with
            # a DAVE-ML model (a TableAero or a TablePropulsion): what the draw's part is
            obj: Any = r.plant.vehicle.aero if d.params["part"] == "aerodynamics" else r.plant.vehicle.propulsion
            applied.append(jnp.asarray(obj.perturbations[d.params["var"]], dtype=float))
        else:
            _, surface, part = d.name.split(".")
            k = SURFACES.index(surface)
            faults_now = r.plant.faults
            assert faults_now is not None  # a fault's draw: the faults were set above
            applied.append(
                {
                    "active": jnp.isfinite(faults_now.onset_time[k]).astype(float),
                    "onset": faults_now.onset_time[k],
                    "effectiveness": faults_now.effectiveness[k],
                }[part]
            )
    return r, (jnp.stack(applied) if applied else jnp.zeros(0))


def _disperses_initial(campaign: Campaign) -> bool:
    return any(d.spec is not None and d.spec.target.split(".")[0] == "initial" for d in campaign.draws)


def run_loop_of(campaign: Campaign, base_loop, base: RunInputs, values, run_index, own_start: bool):
    """The loop that run ``run_index`` of the campaign flies: ``base_loop`` with the run's
    draws ``values`` (SI) applied to the plant (and to the start where ``own_start`` is
    False: a dispersed initial condition), its components' random numbers its own; and the
    values applied. Traceable (the kernel and gain tuning ``vmap`` it)."""
    r, applied = apply_draws(campaign, base, values)
    p = r.plant
    x0 = base_loop.x0 if own_start else state_of(p.earth, p.wind, r.initial)
    loop = replace(base_loop, plant=p, x0=x0)
    if loop.realism is not None:  # each run its own random numbers
        loop = replace(loop, realism_params=replace(loop.realism_params, seed=loop.realism_params.seed + run_index))
    return loop, applied


class CampaignKernel:
    """One controller's compiled batch function for a campaign."""

    def __init__(self, campaign: Campaign, controller: str):
        from rlvsim.config import InputError
        from rlvsim.sim.prepare import prepare

        self.campaign = campaign
        self.controller_name = controller
        sc = campaign.scenario
        self.loop = prepare(sc, campaign.controller_name(controller), campaign.parameters_of(controller))
        self.spec = self.loop.spec
        self.base = base_inputs(sc, with_perturbation=_needs_perturbation(campaign), plant=self.loop.plant)
        self.own_start = not _disperses_initial(campaign)
        trims = (
            hasattr(self.loop.controller, "trim_request")
            and self.loop.controller.trim_request(self.loop.cparams) is not None
        )
        if trims and not self.own_start:
            raise InputError(
                f"{campaign.source}: dispersion: controller {controller!r} trims the start of each run "
                "(its trim holds the initial condition); allowed: no initial.* targets with it"
            )
        act = self.base.plant.vehicle.actuators
        self.deflection_limits_deg = np.degrees(np.asarray(act.position_limit, dtype=float))
        # the plant's limits (a scenario's [plant.actuators] may differ from the vehicle file)
        self.deflection_limit_deg = float(np.max(self.deflection_limits_deg))
        self._rate_limits_deg = jnp.asarray(np.degrees(np.asarray(act.rate_limit, dtype=float)))
        # the prepared loop and the base inputs are arguments, not constants of the program:
        # a batch of one is then the very program that ``rlvsim.simulate`` runs
        self._fn = jax.jit(jax.vmap(self._one, in_axes=(None, None, 0, 0)))
        self._loop_arg = replace(self.loop, meta=None)
        self._reduce_fn = jax.jit(self._reduce)
        #: a float32 kernel's executables, compiled ahead of time: batch shape -> (executable, its inputs)
        self._narrow_runs: dict[tuple, tuple] = {}

    def _one(self, base_loop, base, values, run_index):
        loop, applied = run_loop_of(self.campaign, base_loop, base, values, run_index, self.own_start)
        # all the records are outputs, as in ``rlvsim.simulate``'s program: the compiled loop is
        # then the same (XLA compiles what a program returns), and so are its bits
        return {"records": run(loop), "applied": applied}

    def _reduce(self, out, limits_deg):
        """The chunk's per-run numbers from its records: the metrics by the one
        implementation (``sim.metrics.run_metrics``, vmapped, on the device; ``limits_deg``
        the surfaces' position limits, deg)."""
        rec = out["records"]
        meas = rec.outputs
        tracks = getattr(self.loop.controller, "tracks_reference", True)  # none tracked: no tracking error
        error = rec.info["error"] if tracks else jnp.full_like(rec.info["error"], jnp.nan)
        command = rec.info["command"] if tracks else jnp.full_like(rec.info["command"], jnp.nan)
        n_reg = getattr(rec.controller_state, "n_regularised", jnp.zeros(rec.status.shape, int))
        metrics = jax.vmap(run_metrics, in_axes=(0, 0, 0, 0, 0, None, None))(
            rec.time,
            rec.valid,
            error * R2D,
            meas.deflection * R2D,
            rec.plant_input.deflection_command * R2D,
            limits_deg,
            self.campaign.spec.output.metrics_start,
        )
        metrics = {
            **metrics,
            **jax.vmap(actuator_activity, in_axes=(0, 0, 0, 0, None))(
                rec.time,
                rec.valid,
                meas.deflection * R2D,
                rec.plant_input.deflection_command * R2D,
                self._rate_limits_deg,
            ),
        }
        return {
            "status": rec.status,
            "t_fail": rec.t_fail,
            "n_regularised": n_reg,
            "t": rec.time,
            "ok": rec.valid,
            "error": error,
            "deflection": meas.deflection,
            "attitude": jnp.stack([meas.roll, meas.pitch, meas.yaw], axis=-1),
            "command": command,
            "applied": out["applied"],
            "metrics": {k: metrics[k] for k in STORED_METRICS},
        }

    def _run_narrow(self, values_si: np.ndarray, idx: np.ndarray):
        """The batch's records flown in the loop's 32-bit precision.

        ``arithmetic`` clears JAX's caches as it is entered and left, so that a ``jit``
        called in it traces again each time: the kernel would be traced for every chunk
        (and its float64 reduction after it). The program is instead compiled ahead of
        time, once per batch shape, in the float32 context (``lower(...).compile()``), with
        its loop and base inputs cast and placed on the device; the executable and those
        inputs are kept on the kernel, and every later chunk of that shape calls it
        outside the context: no trace, no cache cleared (tests/test_precision.py)."""
        p = self.spec.precision
        key = values_si.shape
        if key not in self._narrow_runs:
            with arithmetic(p):
                # device arrays in 32 bits (Python numbers of the trees too), the types compiled for
                consts = jax.tree_util.tree_map(jnp.asarray, to_run((self._loop_arg, self.base), p))
                v, i = to_run((values_si, idx), p)
                compiled = self._fn.lower(*consts, jnp.asarray(v), jnp.asarray(i)).compile()
            self._narrow_runs[key] = (compiled, consts)
        compiled, consts = self._narrow_runs[key]
        v, i = to_run((values_si, idx), p)
        return compiled(*consts, v, i)

    def __call__(self, values_si: np.ndarray, run_indices: np.ndarray, pad_to: int = 0) -> dict:
        """Fly the runs whose draws are ``values_si`` (B, n_draws); NumPy records out.

        The batch is padded to ``lanes_for(B, pad_to)`` lanes (one compiled shape per
        campaign chunk size)."""
        values_si = np.asarray(values_si, dtype=float).reshape(len(run_indices), -1)
        n = len(run_indices)
        lanes = lanes_for(n, pad_to)
        idx = np.asarray(run_indices, dtype=np.int64)
        if lanes > n:  # pad with copies of the first run; their results are dropped
            values_si = np.concatenate([values_si, np.repeat(values_si[:1], lanes - n, axis=0)])
            idx = np.concatenate([idx, np.repeat(idx[:1], lanes - n)])
        if self.spec.precision == "float64":
            out = self._fn(self._loop_arg, self.base, jnp.asarray(values_si), jnp.asarray(idx))
        else:  # a float32 campaign flies in 32 bits; its metrics are reduced in 64
            out = to_host(self._run_narrow(values_si, idx))
        out = self._reduce_fn(out, jnp.asarray(self.deflection_limits_deg))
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


def history_times(campaign: Campaign, spec=None):
    """Times (s) of the stored histories, or None when the campaign stores metrics only.
    ``spec``: the runs' ``LoopSpec`` (a controller may sample at its own rate)."""
    from rlvsim.sim.prepare import closed_loop_spec

    hi = campaign.spec.output.history_interval
    if hi is None:
        return None
    spec = closed_loop_spec(campaign.scenario) if spec is None else spec
    times = np.arange(spec.n_blocks + 1) * (spec.save_every * spec.dt_sample)
    return times[:: history_stride(campaign)]


def history_stride(campaign: Campaign) -> int:
    """Records per stored history sample."""
    hi = campaign.spec.output.history_interval
    if hi is None:
        raise ValueError("history_stride: the campaign stores no history (no [output] history_interval)")
    return int(round(hi / campaign.scenario.spec.simulation.output_interval))


# ----------------------------------------------------------------------------- success


def success_of(campaign: Campaign, status: np.ndarray, metrics: dict) -> np.ndarray:
    """Whether each run meets the campaign's criteria (and completed)."""
    c = campaign.spec.criteria
    ok = status == 0
    checks = (
        ("max_abs_error_deg", c.max_abs_error, R2D),
        ("rms_error_deg", c.max_rms_error, R2D),
        ("max_abs_deflection_deg", c.max_abs_deflection, R2D),
        ("time_at_limit_s", c.max_time_at_limit, 1.0),
    )
    for key, limit, factor in checks:
        if limit is not None:
            v = metrics[key]
            ok &= np.all(np.isfinite(v) & (v <= limit * factor), axis=1)
    return ok
