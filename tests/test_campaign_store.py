"""The campaign store: files only where the user said, fill values, checksums, lock,
read-only stores, relative attributes, consolidated metadata (docs/campaigns.md)."""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_campaign import small, store_arrays

from rlvsim.campaign.execute import run_campaign
from rlvsim.campaign.store import MANIFEST, CampaignStore, StoreLock, _claim, _release_claim
from rlvsim.config import InputError


def tree(path: Path) -> dict:
    """Every file below ``path`` (and ``path`` itself if a file) with its bytes."""
    path = Path(path)
    if path.is_file():
        return {path.name: path.read_bytes()}
    return {p.relative_to(path).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(path.rglob("*"))}


def assert_identical(a: Path, b: Path):
    xa, xb = store_arrays(a), store_arrays(b)
    assert sorted(xa) == sorted(xb)
    for name in xa:
        np.testing.assert_array_equal(xa[name], xb[name], err_msg=name)
    assert CampaignStore.open(a).attrs == CampaignStore.open(b).attrs
    assert json.loads((a / MANIFEST).read_text()) == json.loads((b / MANIFEST).read_text())


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished small campaign (6 runs, chunks of 4: chunks 0 and 1), in this process."""
    path = tmp_path_factory.mktemp("finished") / "store"
    run_campaign(small(runs=6), path, workers=0, progress=False)
    return path


@pytest.fixture
def copy(finished, tmp_path):
    dst = tmp_path / "store"
    shutil.copytree(finished, dst)
    return dst


# ----------------------------------------------------------------------------- files only where the user said


def _user_folder(tmp_path: Path) -> Path:
    d = tmp_path / "data"
    (d / "sub").mkdir(parents=True)
    (d / "notes.txt").write_text("mine")
    (d / "big.partial").write_text("a download in progress")
    (d / "sub" / "x.partial").write_text("also mine")
    (tmp_path / ".data.creating-x").mkdir()
    (tmp_path / ".data.creating-x" / "keep.txt").write_text("mine too")
    return d


def test_a_folder_of_user_files_is_refused_and_nothing_is_deleted(tmp_path):
    from typer.testing import CliRunner

    from rlvsim.cli import app

    d = _user_folder(tmp_path)
    before = tree(tmp_path)
    with pytest.raises(
        InputError,
        match=r"exists and is not an rlvsim campaign store \(it holds 3 entries: "
        r"big.partial, notes.txt, sub\).*nothing was changed",
    ):
        run_campaign(small(runs=4), d, workers=0, progress=False)
    assert tree(tmp_path) == before
    res = CliRunner().invoke(
        app, ["campaign", "run", "tests/data/campaign_small.toml", "--store", str(d), "--workers", "0"]
    )
    assert res.exit_code == 2, res.output
    assert "is not an rlvsim campaign store" in res.output and "Traceback" not in res.output
    assert tree(tmp_path) == before
    f = tmp_path / "file.zarr"
    f.write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        CampaignStore.open_or_create(f, small(runs=4), 4)
    assert f.read_text() == "x"


def test_a_new_store_leaves_files_beside_it_alone_and_an_empty_folder_is_accepted(tmp_path):
    (tmp_path / ".new.creating-x").mkdir()
    (tmp_path / ".new.creating-x" / "keep.txt").write_text("mine")
    (tmp_path / "dl.partial").write_text("mine")
    with CampaignStore.open_or_create(tmp_path / "new", small(runs=4), 4) as store:
        assert store.pending() == [(0, 0)]
    assert (tmp_path / ".new.creating-x" / "keep.txt").read_text() == "mine"
    assert (tmp_path / "dl.partial").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".new.creating-x", "dl.partial", "new"]
    (tmp_path / "empty").mkdir()
    with CampaignStore.open_or_create(tmp_path / "empty", small(runs=4), 4):
        pass
    assert (tmp_path / "empty" / MANIFEST).is_file()


def test_resume_removes_only_its_own_temporary_files(copy):
    ours = copy / "status" / ("0." + "ab" * 16 + ".partial")  # Zarr's name for a chunk being written
    ours.write_text("half a chunk")
    user = copy / "status" / "notes.partial"
    user.write_text("not zarr's")
    summary = run_campaign(small(runs=6), copy, workers=0, progress=False)
    assert summary.chunks_computed == 0
    assert not ours.exists() and user.read_text() == "not zarr's"


# ----------------------------------------------------------------------------- fill values, metadata


def test_every_array_has_a_missing_fill_value_and_missing_chunks_read_as_missing(copy):
    for zarray in copy.glob("*/.zarray"):
        meta = json.loads(zarray.read_text())
        if meta["dtype"].lstrip("<|>")[0] in "if" and zarray.parent.name not in ("run",):
            assert meta["fill_value"] is not None, zarray
    for name in ("status", "success", "n_regularised", "done"):
        assert json.loads((copy / name / ".zarray").read_text())["fill_value"] == -1, name
    (copy / "status" / "0.0").unlink()
    raw = CampaignStore.open(copy).group["status"][...]
    assert np.all(raw[0, :4] == -1)  # missing, not 0 (COMPLETED)


def test_xarray_opens_the_store_without_a_consolidation_warning(finished):
    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(str(finished))
        assert int((ds["status"] == 0).sum()) + int((ds["status"] > 0).sum()) == 6
    assert (finished / ".zmetadata").is_file()


def test_attributes_hold_no_absolute_path(finished):
    text = (finished / ".zattrs").read_text() + (finished / ".zmetadata").read_text()
    for root in (str(Path.cwd()), str(finished.parent), str(Path(__file__).parent)):
        assert root not in text
    payload = json.loads(CampaignStore.open(finished).attrs["payload"])
    assert payload["source"] == "campaign_small.toml" and payload["base_dir"] is None


def test_a_relative_scenario_path_is_stored_relative_to_the_store(tmp_path):
    from rlvsim.campaign.spec import load_campaign
    from rlvsim.scenario import resolve_scenario_path

    shutil.copy(resolve_scenario_path("case2"), tmp_path / "my_case.toml")
    src = (Path(__file__).parent / "data" / "campaign_small.toml").read_text()
    (tmp_path / "c.toml").write_text(
        src.replace('scenario = "case2"', 'scenario = "my_case.toml"').replace("runs = 10", "runs = 4")
    )
    path = tmp_path / "runs" / "s"
    with CampaignStore.open_or_create(path, load_campaign(tmp_path / "c.toml"), 4):
        pass
    store = CampaignStore.open(path)
    assert json.loads(store.attrs["payload"])["base_dir"] == "../.."
    assert str(tmp_path) not in (path / ".zattrs").read_text()
    assert store.campaign().scenario_path == str((tmp_path / "my_case.toml").resolve())


# ----------------------------------------------------------------------------- damage


def _report(path, out):
    from rlvsim.analysis.campaign_report import write_campaign_report

    return write_campaign_report(path, out)


@pytest.mark.parametrize(
    "damage, file, expect",
    [
        (lambda f: f.unlink(), "status/0.0", "missing"),
        (lambda f: f.unlink(), "success/0.1", "missing"),
        (lambda f: f.write_bytes(f.read_bytes()[:9]), "max_abs_error_deg/0.1.0", "damaged"),
        (lambda f: _flip_byte(f), "rms_error_deg/0.0.0", "damaged"),
    ],
)
def test_a_damaged_chunk_is_reported_by_name_and_recomputed_on_resume(finished, copy, tmp_path, damage, file, expect):
    from rlvsim.campaign.replay import replay_run

    damage(copy / file)
    name = re.escape(f"{file}: {expect}")
    with pytest.raises(InputError, match=name + r".*Rerun `rlvsim campaign run`"):
        _report(copy, tmp_path / "r")
    chunk = int(file.split("/")[1].split(".")[1])
    with pytest.raises(InputError, match=name):
        replay_run(copy, 4 * chunk + 1)
    replay_run(copy, 4 * (1 - chunk) + 1)  # the other chunk is intact: it replays
    summary = run_campaign(small(runs=6), copy, workers=0, progress=False)
    assert summary.chunks_computed == 1 and summary.chunks_skipped == 1
    assert [r.split(":")[0] for r in summary.repaired] == [file]
    assert_identical(finished, copy)
    paths = _report(copy, tmp_path / "r")
    html = paths["report"].read_text()
    assert "<h2>Statuses</h2>" in html and "hit the ground: altitude below 0 m" in html
    import pandas as pd

    success = pd.read_csv(paths["success"])
    assert {"nonfinite_state", "diverged", "ground", "below_atmosphere"} <= set(success.columns)
    assert success.loc[0, "runs"] == 6


def _flip_byte(path: Path):
    b = bytearray(path.read_bytes())
    b[len(b) // 2] ^= 0x55
    path.write_bytes(bytes(b))


def test_cli_report_on_a_truncated_chunk_exits_2_without_a_traceback(copy):
    from typer.testing import CliRunner

    from rlvsim.cli import app

    f = copy / "t_fail_s" / "0.0"
    f.write_bytes(f.read_bytes()[:5])
    for args in (
        ["campaign", "report", str(copy), "--out", str(copy.parent / "r")],
        ["campaign", "replay", str(copy), "1"],
    ):
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 2, res.output
        assert "t_fail_s/0.0: damaged" in res.output and "Traceback" not in res.output
        assert "RuntimeError" not in res.output


@pytest.mark.parametrize(
    "target, text, expect",
    [
        (".zattrs", "{not json", r"\.zattrs: damaged: not valid JSON"),
        (".zattrs", '{"format": "rlvsim-campaign-3"}', r"\.zattrs: damaged: lacks campaign, scenario"),
        ("status/.zarray", "{}", r"status/\.zarray: damaged: its SHA-256 differs"),
        (MANIFEST, "[1, 2", rf"{MANIFEST}: damaged: not valid JSON"),
        (MANIFEST, '{"format": "x"}', rf"{MANIFEST}: damaged: not an rlvsim manifest"),
    ],
)
def test_damaged_metadata_names_the_file(copy, tmp_path, target, text, expect):
    from rlvsim.campaign.replay import replay_run

    (copy / target).write_text(text)
    with pytest.raises(InputError, match=expect):
        _report(copy, tmp_path / "r")
    with pytest.raises(InputError, match=expect):
        replay_run(copy, 0)
    with pytest.raises(InputError, match=expect):
        run_campaign(small(runs=6), copy, workers=0, progress=False)


def test_deleted_metadata_is_named(copy, tmp_path):
    (copy / "draw_value" / ".zarray").unlink()
    with pytest.raises(InputError, match=r"draw_value/\.zarray: missing"):
        _report(copy, tmp_path / "r")


# ----------------------------------------------------------------------------- concurrent writers


def test_a_second_writer_is_refused_with_the_holders_pid(copy):
    held = StoreLock(copy, copy / ".rlvsim-lock").acquire()
    try:
        before = tree(copy)
        with pytest.raises(InputError, match=rf"another process \(pid {os.getpid()}\) is writing this store"):
            run_campaign(small(runs=6), copy, workers=0, progress=False)
        assert tree(copy) == before
    finally:
        held.release()
    assert run_campaign(small(runs=6), copy, workers=0, progress=False).chunks_computed == 0


def test_a_second_creator_is_refused_and_leaves_nothing(tmp_path):
    path = tmp_path / "new"
    fd, _ = _claim(path)  # as if another process were creating the store right now
    try:
        with pytest.raises(InputError, match=rf"another process \(pid {os.getpid()}\) is creating this store"):
            run_campaign(small(runs=4), path, workers=0, progress=False)
        assert sorted(p.name for p in tmp_path.iterdir()) == [".new.rlvsim-creating"]
    finally:
        _release_claim(path, fd)
    assert list(tmp_path.iterdir()) == []


def test_a_stale_claim_of_a_killed_creator_is_cleaned_up(tmp_path):
    path = tmp_path / "new"
    fd, info = _claim(path)
    (tmp_path / info["tmp"]).mkdir()  # its half-created store
    os.close(fd)  # the creator dies: its flock goes, its files stay
    (tmp_path / ".new.creating-1-0000").mkdir()  # not the claim's: kept
    with CampaignStore.open_or_create(path, small(runs=4), 4):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == [".new.creating-1-0000", "new"]


# ----------------------------------------------------------------------------- read-only stores


def _set_writable(path: Path, writable: bool):
    for p in [path, *path.rglob("*")]:
        mode = stat.S_IMODE(p.stat().st_mode)
        p.chmod(mode | 0o200 if writable else mode & ~0o222)


def test_report_and_replay_read_a_read_only_store_and_run_refuses(copy, tmp_path):
    from rlvsim.campaign.replay import replay_run

    _set_writable(copy, False)
    try:
        before = tree(copy)
        paths = _report(copy, tmp_path / "r")
        assert paths["success"].is_file()
        assert replay_run(copy, 2).identical
        with pytest.raises(InputError, match="the store is read-only; `campaign run` needs to write"):
            run_campaign(small(runs=6), copy, workers=0, progress=False)
        assert tree(copy) == before
    finally:
        _set_writable(copy, True)


def test_a_writer_in_another_process_holds_the_store(copy):
    import subprocess
    import sys

    code = (
        "import sys; from pathlib import Path; from rlvsim.campaign.store import StoreLock; "
        "p = Path(sys.argv[1]); StoreLock(p, p / '.rlvsim-lock').acquire(); print('locked', flush=True); "
        "sys.stdin.read()"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(copy)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(InputError, match=rf"another process \(pid {proc.pid}\) is writing this store"):
            run_campaign(small(runs=6), copy, workers=0, progress=False)
    finally:
        proc.stdin.close()
        proc.wait(timeout=60)
    assert run_campaign(small(runs=6), copy, workers=0, progress=False).chunks_computed == 0  # released on exit
