"""Dispersion campaigns: campaign files, per-run draws, the batched kernel, the Zarr
store, Dask execution, replay (docs/campaigns.md)."""

from rlvsim.campaign.spec import Campaign, load_campaign

__all__ = ["Campaign", "load_campaign"]
