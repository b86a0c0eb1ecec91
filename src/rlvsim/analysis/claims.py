"""The paper's claims checked against rlvsim's runs, and CAFHC against AFHC per scenario.

Each claim row holds the paper's claim, the paper's value, rlvsim's value and a verdict
that is computed from the runs (nothing here is typed in by hand). Runs are
``xarray.Dataset`` objects as ``rlvsim.simulate`` returns them, keyed
``runs[scenario][controller]``.

Definitions:

* tracking error after the transient: max |error| over ``time >= t_start`` (2 s);
* deflection limits are judged on the *commanded* deflection, before the actuator's
  limiter (``deflection_command``);
* "CAFHC tracks better than AFHC": the sum over channels of the RMS error after
  ``t_start``; the relative difference is ``(AFHC - CAFHC) / AFHC``;
* two error histories are *indistinguishable on a figure* when their largest
  difference at any instant is below ``INDISTINGUISHABLE`` (2 %) of the figure's
  error range (the largest |error| of either), about a line width on the paper's plots.
"""

from __future__ import annotations

import math

import numpy as np

from rlvsim.analysis.metrics import deflection_limit_deg, values_deg

INDISTINGUISHABLE = 0.02
T_START = 2.0


def _late(ds, t_start=T_START):
    return values_deg(ds["error"].sel(time=slice(t_start, None)))


def max_late_error(ds, t_start=T_START) -> float:
    """Largest |error| of any channel after ``t_start`` (deg)."""
    e = _late(ds, t_start)
    return float(np.nanmax(np.abs(e))) if e.size else math.nan


def rms_sum(ds, t_start=T_START) -> float:
    """Sum over channels of the RMS error after ``t_start`` (deg)."""
    e = _late(ds, t_start)
    return float(np.sum(np.sqrt(np.nanmean(e**2, axis=0)))) if e.size else math.nan


def max_commanded_deflection(ds) -> tuple[float, str]:
    """Largest |commanded deflection| (deg) and the surface that has it."""
    c = np.abs(values_deg(ds["deflection_command"]))
    k = int(np.nanargmax(np.nanmax(c, axis=0)))
    return float(np.nanmax(c)), str(ds["surface"].values[k])


def time_commanded_beyond_limit(ds) -> float:
    """Time (s) during which any surface is commanded beyond its limit."""
    c = np.abs(values_deg(ds["deflection_command"]))
    lims = np.array([deflection_limit_deg(ds, str(s)) for s in ds["surface"].values])
    beyond = np.any(c > lims[None, :] + 1e-6, axis=1)
    dt = float(np.median(np.diff(ds["time"].values))) if ds.sizes["time"] > 1 else 0.0
    return float(beyond.sum() * dt)


def error_difference(a, b) -> tuple[float, float]:
    """(largest |e_a - e_b| at any instant and channel, the figure's error range), deg."""
    ea, eb = values_deg(a["error"]), values_deg(b["error"])
    n = min(len(ea), len(eb))
    diff = float(np.nanmax(np.abs(ea[:n] - eb[:n])))
    span = float(max(np.nanmax(np.abs(ea)), np.nanmax(np.abs(eb))))
    return diff, span


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def compare_pair(cafhc, afhc, scenario: str) -> dict:
    """CAFHC against AFHC on one scenario (one row)."""
    rc, ra = rms_sum(cafhc), rms_sum(afhc)
    rel = (ra - rc) / ra if ra > 0 else math.nan
    diff, span = error_difference(cafhc, afhc)
    same = diff < INDISTINGUISHABLE * span
    tau = np.asarray(cafhc["tau"].values, dtype=float) if "tau" in cafhc else np.zeros(1)
    dt = float(np.median(np.diff(cafhc["time"].values)))
    if same:
        verdict = f"indistinguishable (largest difference {diff:.2g} of {span:.2g} deg)"
    elif rel > 0:
        verdict = f"CAFHC better (RMS sum {100 * rel:.1f} % lower)"
    else:
        verdict = f"AFHC better (CAFHC's RMS sum {-100 * rel:.1f} % higher)"
    return {
        "scenario": scenario, "cafhc_rms_sum_deg": rc, "afhc_rms_sum_deg": ra, "relative_difference": rel,
        "cafhc_max_late_error_deg": max_late_error(cafhc), "afhc_max_late_error_deg": max_late_error(afhc),
        "max_error_difference_deg": diff, "error_range_deg": span,
        "cafhc_max_command_deg": max_commanded_deflection(cafhc)[0],
        "afhc_max_command_deg": max_commanded_deflection(afhc)[0],
        "cafhc_time_beyond_limit_s": time_commanded_beyond_limit(cafhc),
        "tau_max": float(np.max(tau)), "tau_partial_s": float(np.sum((tau > 0) & (tau < 1)) * dt),
        "verdict": verdict,
    }


def paper_claims(runs: dict) -> list[dict]:
    """The paper's quantitative claims (NOTES.md, "What the paper claims"), judged on ``runs``.

    Uses ``case1``, ``case2`` and, for the Fig. 4 transient, ``case1_transient`` when present."""
    rows = []
    c2 = runs.get("case2", {})
    if "cafhc" in c2:
        worst = max_late_error(c2["cafhc"])
        rows.append({"claim": "Case 2: the max tracking error of roll, pitch and yaw does not exceed 0.65 deg "
                              "(CAFHC, after the 2-s transient)",
                     "paper": "<= 0.65 deg", "rlvsim": f"{worst:.3g} deg",
                     "verdict": "reproduced" if worst <= 0.65 else "not reproduced"})
    tr = runs.get("case1_transient", {}).get("cafhc")
    if tr is not None:
        t = tr["time"].values
        e = values_deg(tr["error"].sel(channel="pitch"))
        k = int(np.argmin(np.abs(t - 0.25)))
        change = float(abs(e[k] - e[0]))
        late = max_late_error(tr)
        cmd, surf = max_commanded_deflection(tr)
        beyond = time_commanded_beyond_limit(tr)
        ok = change >= 8.0 and late < 1.0
        why = ("" if ok else f"; the {surf} is commanded to {cmd:.3g} deg and held at its limit for "
               f"{beyond:.2f} s, so the error cannot move faster at this dynamic pressure")
        rows.append({"claim": "Case 1 (Fig. 4): the pitch error changes by about 10 deg within 0.25 s, then "
                              "converges to a small neighbourhood of zero (case1_transient, CAFHC)",
                     "paper": "about 10 deg in 0.25 s",
                     "rlvsim": f"{change:.3g} deg in 0.25 s; max error after 2 s {late:.3g} deg",
                     "verdict": ("reproduced" if ok else "not reproduced") + why})
    for case in ("case1", "case2"):
        for ctrl in ("cafhc", "afhc"):
            ds = runs.get(case, {}).get(ctrl)
            if ds is None:
                continue
            cmd, surf = max_commanded_deflection(ds)
            lim = deflection_limit_deg(ds, surf)
            rows.append({"claim": f"{case}: all deflections stay within +-20 deg ({ctrl.upper()}, commanded)",
                         "paper": "within +-20 deg", "rlvsim": f"{cmd:.3g} deg ({surf})",
                         "verdict": "reproduced" if cmd <= lim else "not reproduced"})
    for case in ("case1", "case2"):
        pair = runs.get(case, {})
        if "cafhc" in pair and "afhc" in pair:
            row = compare_pair(pair["cafhc"], pair["afhc"], case)
            better = row["relative_difference"] > 0
            rows.append({"claim": f"{case}: CAFHC tracks better than AFHC (sum of the channels' RMS error after 2 s)",
                         "paper": "CAFHC better (figures only)",
                         "rlvsim": f"CAFHC {row['cafhc_rms_sum_deg']:.4g} deg, AFHC {row['afhc_rms_sum_deg']:.4g} deg "
                                   f"({_pct(row['relative_difference'])})",
                         "verdict": ("reproduced" if better else "not reproduced") + "; " + row["verdict"]})
    return rows
