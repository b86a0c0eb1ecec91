"""The campaign store: one Zarr group, written chunk by chunk, safe to kill at any moment.

Layout (xarray-readable, ``xarray.open_zarr(path)``), dimensions ``controller``,
``run``, ``draw``, ``channel`` (roll, pitch, yaw), ``surface`` (aileron, elevator,
rudder) and, with histories, ``history_time``:

* ``draw_value(controller, run, draw)``: each run's draws in the campaign file's units
  (``draw_unit``), the same for every controller;
* ``parameter_value(controller, run, draw)``: the value the run's model actually had
  (SI, ``parameter_unit``), read back from the PyTrees it flew;
* ``status(controller, run)``: ``rlvsim.sim.status.Status`` code (-1: not run yet),
  ``t_fail_s``, ``success`` (1/0, -1 not run), ``n_regularised``;
* ``max_abs_error_deg``, ``rms_error_deg`` (controller, run, channel),
  ``max_abs_deflection_deg``, ``time_at_limit_s`` (controller, run, surface);
* optionally ``error_deg(controller, run, history_time, channel)`` and
  ``deflection_deg(controller, run, history_time, surface)``;
* ``done(controller, run)``: 1 once the run's chunk is completely written.

Crash safety. The store is created complete (metadata, fill values) in a temporary
folder and renamed into place, so it exists whole or not at all. Each campaign chunk
is one Zarr chunk of every array; Zarr writes each chunk file through a temporary
file and a rename. A chunk's data are written first and its ``done`` flags last, so
a SIGKILL loses at most the chunks whose ``done`` is not yet written, and resuming
recomputes exactly those (bit-identical, so the store ends identical to an
uninterrupted run's). Attributes hold only what defines the campaign (no times or
paths), so two stores of one campaign compare equal.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from rlvsim.campaign.spec import Campaign, campaign_from_payload
from rlvsim.config import InputError
from rlvsim.vehicle.model import SURFACES

CHANNELS = ("roll", "pitch", "yaw")
FORMAT = "rlvsim-campaign-1"

_PER_CHANNEL = {"max_abs_error_deg": ("deg", "max |tracking error| over t >= metrics_start"),
                "rms_error_deg": ("deg", "time-weighted RMS tracking error over t >= metrics_start")}
_PER_SURFACE = {"max_abs_deflection_deg": ("deg", "max |deflection| over the run"),
                "time_at_limit_s": ("s", "time the surface is at its position limit")}


class CampaignStore:
    """A campaign's Zarr store on disk (see the module docstring)."""

    def __init__(self, path: Path):
        import zarr

        self.path = Path(path)
        self.group = zarr.open_group(str(self.path), mode="r+")
        attrs = dict(self.group.attrs)
        if attrs.get("format") != FORMAT:
            raise InputError(f"{self.path}: not an rlvsim campaign store")
        self.attrs = attrs
        self.chunk_size = int(attrs["chunk_size"])
        self.runs = int(attrs["runs"])
        self.controllers = list(attrs["controllers"])
        self.history = bool(attrs["history"])

    # ------------------------------------------------------------------ creation
    @classmethod
    def open_or_create(cls, path, campaign: Campaign, chunk_size: int) -> "CampaignStore":
        """Open the store of ``campaign`` at ``path`` (it must be that campaign's), or create it."""
        path = Path(path)
        _remove_leftovers(path)
        if path.exists():
            store = cls.open(path)
            if store.attrs["fingerprint"] != campaign.fingerprint_hash():
                raise InputError(f"{path}: the store holds another campaign ({store.attrs['campaign']!r}, "
                                 f"{store.runs} runs); give a new --store path, or the same file and --runs "
                                 "to resume it")
            return store
        _create(path, campaign, chunk_size)
        return cls(path)

    @classmethod
    def open(cls, path) -> "CampaignStore":
        path = Path(path)
        if not ((path / ".zgroup").is_file() or (path / "zarr.json").is_file()):
            raise InputError(f"{path}: no campaign store there; allowed: a store written by `rlvsim campaign run`")
        return cls(path)

    def campaign(self) -> Campaign:
        return campaign_from_payload(json.loads(self.attrs["payload"]))

    @property
    def payload_json(self) -> str:
        return self.attrs["payload"]

    # ------------------------------------------------------------------ progress
    def n_chunks(self) -> int:
        return -(-self.runs // self.chunk_size)

    def chunk_runs(self, k: int) -> tuple[int, int]:
        return k * self.chunk_size, min((k + 1) * self.chunk_size, self.runs)

    def done(self) -> np.ndarray:
        """(controller, run) bool: runs whose chunk is completely written."""
        return np.asarray(self.group["done"][...]) == 1

    def pending(self) -> list[tuple[int, int]]:
        """(controller index, chunk index) of every chunk still to compute."""
        done = self.done()
        out = []
        for c in range(len(self.controllers)):
            for k in range(self.n_chunks()):
                a, b = self.chunk_runs(k)
                if not done[c, a:b].all():
                    out.append((c, k))
        return out

    # ------------------------------------------------------------------ writing
    def write_chunk(self, controller_index: int, chunk_index: int, result: dict):
        a, b = self.chunk_runs(chunk_index)
        if result["status"].shape[0] != b - a:
            raise ValueError(f"chunk {chunk_index}: {result['status'].shape[0]} runs, expected {b - a}")
        g, c = self.group, controller_index
        for name in ("draw_value", "parameter_value", "status", "t_fail_s", "success", "n_regularised",
                     *_PER_CHANNEL, *_PER_SURFACE):
            g[name][c, a:b] = result[name]
        if self.history:
            g["error_deg"][c, a:b] = result["error_deg"]
            g["deflection_deg"][c, a:b] = result["deflection_deg"]
        g["done"][c, a:b] = np.ones(b - a, dtype=np.int8)

    # ------------------------------------------------------------------ reading
    def dataset(self):
        import xarray as xr

        return xr.open_zarr(str(self.path), consolidated=False)


def _remove_leftovers(path: Path):
    """Remove half-created stores and Zarr's temporary chunk files left by a kill."""
    parent = path.parent if str(path.parent) else Path(".")
    if parent.is_dir():
        for p in parent.glob(f".{path.name}.creating-*"):
            shutil.rmtree(p, ignore_errors=True)
    if path.is_dir():
        for p in path.rglob("*.partial"):
            p.unlink(missing_ok=True)


def _create(path: Path, campaign: Campaign, chunk_size: int):
    import dask.array as da
    import xarray as xr

    from rlvsim.campaign.kernel import history_times

    nc, n, nd = len(campaign.controllers), campaign.runs, len(campaign.draws)
    cs = min(chunk_size, n)

    def empty(shape, dtype, fill):
        chunks = (1, cs) + tuple(shape[2:])
        return da.full(shape, fill, dtype=dtype, chunks=chunks)

    from rlvsim.campaign.targets import TARGETS
    from rlvsim.config import SI_NAMES

    param_units = []
    for d in campaign.draws:
        if d.spec is not None:
            param_units.append(SI_NAMES[TARGETS[d.spec.target].dimension])
        else:
            param_units.append({"active": "1", "onset": "s", "effectiveness": "1"}[d.name.split(".")[-1]])
    coords = {
        "controller": list(campaign.controllers), "run": np.arange(n, dtype=np.int64),
        "draw": [d.name for d in campaign.draws], "channel": list(CHANNELS), "surface": list(SURFACES),
        "draw_unit": ("draw", [d.unit for d in campaign.draws]), "parameter_unit": ("draw", param_units),
    }
    cr = ("controller", "run")
    data = {
        "draw_value": (cr + ("draw",), empty((nc, n, nd), "f8", np.nan),
                       {"long_name": "the run's draws, in the campaign file's units (draw_unit)"}),
        "parameter_value": (cr + ("draw",), empty((nc, n, nd), "f8", np.nan),
                            {"long_name": "the value the run's model had (SI, parameter_unit)"}),
        "status": (cr, empty((nc, n), "i1", -1),
                   {"long_name": "run status code (rlvsim.sim.status.Status); -1: not run",
                    "flag_values": "0 1 2 3",
                    "flag_meanings": "completed nonfinite_state below_atmosphere above_atmosphere"}),
        "t_fail_s": (cr, empty((nc, n), "f8", np.nan), {"units": "s", "long_name": "time the run failed"}),
        "success": (cr, empty((nc, n), "i1", -1),
                    {"long_name": "1: completed and met every criterion of the campaign; 0: not; -1: not run"}),
        "n_regularised": (cr, empty((nc, n), "i8", -1),
                          {"long_name": "controller samples that needed a regularised inverse"}),
        "done": (cr, empty((nc, n), "i1", 0), {"long_name": "1 once the run's chunk is written"}),
    }
    for name, (units, long_name) in _PER_CHANNEL.items():
        data[name] = (cr + ("channel",), empty((nc, n, 3), "f8", np.nan), {"units": units, "long_name": long_name})
    for name, (units, long_name) in _PER_SURFACE.items():
        data[name] = (cr + ("surface",), empty((nc, n, 3), "f8", np.nan), {"units": units, "long_name": long_name})
    th = history_times(campaign)
    if th is not None:
        coords["history_time"] = ("history_time", th, {"units": "s"})
        data["error_deg"] = (cr + ("history_time", "channel"), empty((nc, n, th.size, 3), "f8", np.nan),
                             {"units": "deg", "long_name": "tracking error, command - attitude"})
        data["deflection_deg"] = (cr + ("history_time", "surface"), empty((nc, n, th.size, 3), "f8", np.nan),
                                  {"units": "deg", "long_name": "control-surface deflection"})
    c = campaign.spec
    attrs = {
        "format": FORMAT, "campaign": campaign.name, "description": c.campaign.description,
        "scenario": campaign.scenario.name, "controllers": list(campaign.controllers), "runs": n,
        "seed": c.campaign.seed, "chunk_size": cs, "history": th is not None,
        "metrics_start_s": c.output.metrics_start, "fingerprint": campaign.fingerprint_hash(),
        "payload": json.dumps(campaign.to_payload(), sort_keys=True),
        "criteria": json.dumps(c.criteria.model_dump(mode="json"), sort_keys=True),
    }
    ds = xr.Dataset({k: (dims, arr, a) for k, (dims, arr, a) in data.items()}, coords=coords, attrs=attrs)
    tmp = path.parent / f".{path.name}.creating-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    # every chunk is written with its fill value (-1: not run, NaN), so a fresh store reads back
    # exactly what it says and a finished one has no missing chunk files
    ds.to_zarr(str(tmp), mode="w", consolidated=False, zarr_format=2)
    os.rename(tmp, path)
