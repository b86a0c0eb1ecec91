"""The run cache (``rlvsim.sim.executables``): a compiled run kept whole on disk, so that a
new process neither traces nor compiles a run it has flown before. The records it gives
are the compiled run's, bit for bit; its key changes with what the trace depends on and
with nothing else; what it cannot key, and a damaged file, are compiled as before."""

import hashlib
import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from rlvsim import _cache
from rlvsim._pytree import pytree_dataclass, replace, static_field
from rlvsim.scenario import load_scenario
from rlvsim.sim import executables
from rlvsim.sim.closed_loop import _run_compiled, _run_whole, run
from rlvsim.sim.prepare import prepare

DURATION = 0.02
_traces: list[float] = []
_listening: list[bool] = [False]
jax.monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: _traces.append(secs) if _listening[0] and name.endswith("jaxpr_trace_duration") else None
)


@pytest.fixture
def run_cache(tmp_path, monkeypatch):
    """The run cache on, in a folder of its own, with this process's table and counts empty."""
    folder = tmp_path / _cache.RUNS_SUBDIR
    monkeypatch.setattr(_cache, "_runs", str(folder))
    monkeypatch.setattr(executables, "counts", dict.fromkeys(executables.counts, 0))
    executables.clear()
    yield folder
    executables.clear()


@pytest.fixture(scope="module")
def short():
    return load_scenario("case2").with_duration(DURATION)


def _whole(loop):
    return replace(loop, meta=None, chunk_blocks=0)


def _same(a, b) -> bool:
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(
        np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True) for x, y in zip(la, lb, strict=True)
    )


def test_a_run_from_the_cache_is_the_compiled_run_bit_for_bit_and_is_not_traced_again(run_cache, short):
    loop = prepare(short, "pid")
    reference = _run_compiled(_whole(loop))
    stored = run(loop)
    assert executables.counts["compiled"] == 1
    assert len(list(run_cache.glob("*.bin"))) == 1
    executables.clear()  # as a new process: the file only
    _listening[0] = True
    try:
        loaded = run(loop)
    finally:
        _listening[0] = False
    assert executables.counts["loaded"] == 1
    assert _traces == []  # neither the loop nor anything else was traced
    assert _same(stored, reference) and _same(loaded, reference)
    assert int(loaded.status) == 0


def test_the_key_is_made_of_what_the_trace_depends_on_and_of_nothing_else(short):
    loop = _whole(prepare(short, "pid"))
    k = executables.key(_run_whole, loop)
    assert k is not None
    assert executables.key(_run_whole, _whole(prepare(short, "pid"))) == k  # prepared again
    # the numbers are arguments: other gains, another start, the same program
    gains = jax.tree_util.tree_map(
        lambda a: a * 1.5 if np.issubdtype(np.asarray(a).dtype, np.floating) else a, loop.cparams
    )
    assert executables.key(_run_whole, replace(loop, cparams=gains)) == k
    # the structure is the program: a longer run, another law, another leaf dtype, another function
    assert executables.key(_run_whole, _whole(prepare(short.with_duration(2 * DURATION), "pid"))) != k
    assert executables.key(_run_whole, _whole(prepare(short, "lqr"))) != k
    x0_32 = jax.tree_util.tree_map(lambda a: np.asarray(a, dtype=np.float32), loop.x0)
    assert executables.key(_run_whole, replace(loop, x0=x0_32)) != k
    assert executables.key(run, loop) != k


@pytree_dataclass
class _Holder:
    value: float
    how: object = static_field()


class _UserLaw:
    """A stand-in for a user's controller: code outside rlvsim."""


def test_what_it_cannot_write_out_is_not_keyed(short):
    """Code outside rlvsim (a user's controller, function or PyTree class), whose changes
    the package's hash does not see, makes the run unkeyable: it is compiled as before."""
    loop = _whole(prepare(short, "pid"))
    assert executables.key(_run_whole, loop) is not None
    assert executables.key(_run_whole, replace(loop, controller=_UserLaw())) is None
    assert executables.key(_run_whole, replace(loop, controller=lambda *a: a)) is None
    assert executables.key(_run_whole, replace(loop, controller=np.tanh)) is None
    assert executables.key(_run_whole, _Holder(1.0, "linear")) is None
    # an object that cannot be written out at all (slots, no fields): not keyed, not failed
    slotted = type("Slotted", (), {"__slots__": ("a",), "__module__": "rlvsim.control.slotted"})()
    assert executables.key(_run_whole, replace(loop, controller=slotted)) is None
    with pytest.raises(executables._Unkeyable, match="_UserLaw"):
        executables._canonical(_UserLaw())


def test_a_damaged_entry_is_removed_and_compiled_again(run_cache, short):
    loop = prepare(short, "pid")
    first = run(loop)
    (entry,) = run_cache.glob("*.bin")
    entry.write_bytes(b"not an executable")
    executables.clear()
    again = run(loop)
    assert executables.counts == {"compiled": 2, "loaded": 0, "refused": 0, "failed": 1, "unstored": 0}
    assert _same(first, again)
    executables.clear()
    run(loop)
    assert executables.counts["loaded"] == 1  # the entry written again loads


def test_a_run_that_cannot_be_stored_flies_and_says_so(run_cache, short):
    loop = prepare(short, "pid")
    run_cache.parent.mkdir(parents=True, exist_ok=True)
    run_cache.write_text("a file where the folder should be")  # the folder cannot be made
    with pytest.warns(UserWarning, match="could not store a compiled run"):
        records = run(loop)
    assert executables.counts["unstored"] == 1 and int(records.status) == 0
    assert _same(records, _run_compiled(_whole(loop)))


@pytest.mark.parametrize(
    "refusal",
    [
        NotImplementedError("serialize_executables with const_args"),
        ValueError("Compilation does not support serialization"),
    ],
)
def test_a_run_jax_will_not_serialize_flies_and_says_so(run_cache, short, monkeypatch, refusal):
    """JAX's ``serialize`` refuses some executables (its own messages): the run flies, the
    refusal is counted and said, nothing is written."""
    import jax.experimental.serialize_executable as se

    def refuse(exe):
        raise refusal

    monkeypatch.setattr(se, "serialize", refuse)
    with pytest.warns(UserWarning, match=str(refusal)):
        records = run(prepare(short, "pid"))
    assert executables.counts["unstored"] == 1 and int(records.status) == 0
    assert not list(run_cache.glob("*.bin"))


def test_a_process_keeps_only_the_most_recently_used_runs(monkeypatch):
    """A long-lived process (a campaign worker, a notebook) does not hold every run it has
    flown: past ``KEEP``, the least recently used loaded run is let go."""
    monkeypatch.setattr(executables, "KEEP", 2)
    executables.clear()
    for k in ("a", "b", "c"):
        executables._keep(k, object())
    assert list(executables._loaded) == ["b", "c"]
    executables._loaded.move_to_end("b")  # used again (what ``compiled`` does on a hit)
    executables._keep("d", object())
    assert list(executables._loaded) == ["b", "d"]
    executables.clear()


def test_the_cache_is_off_where_the_compilation_cache_is(monkeypatch, short):
    monkeypatch.setattr(_cache, "_runs", None)
    assert executables.compiled(_run_whole, _whole(prepare(short, "pid"))) is None


_CHILD = textwrap.dedent(
    """
    import hashlib, json, sys
    import numpy as np, jax
    from rlvsim._cache import enable_compilation_cache
    enable_compilation_cache()
    from rlvsim.scenario import load_scenario
    from rlvsim.sim import executables
    from rlvsim.sim.prepare import prepare
    from rlvsim.sim.closed_loop import run
    records = run(prepare(load_scenario("case2").with_duration(float(sys.argv[1])), "pid"))
    digest = hashlib.sha256(b"".join(np.asarray(a).tobytes() for a in jax.tree_util.tree_leaves(records))).hexdigest()
    print("CHILD" + json.dumps({"counts": executables.counts, "records": digest}))
    """
)


def test_a_new_process_loads_and_flies_the_run_this_one_stored(run_cache, short, tmp_path):
    """The key is the same in every process (nothing in it depends on addresses or on the
    order of a set), so a new process loads the run this one stored and flies it, with
    the same records. Here JAX's cache already holds the program when the run is stored:
    the run is then compiled afresh to be stored, for an executable loaded from JAX's
    cache serializes without some of its kernels, and a process that loaded it failed to
    run ("Function ... not found")."""
    loop = prepare(short, "pid")
    reference = _run_compiled(_whole(loop))  # into JAX's persistent cache
    jax.clear_caches()  # as a new process: the program is on disk only, in JAX's cache
    run(loop)
    assert executables.counts["compiled"] == 1
    env = dict(os.environ, RLVSIM_CACHE_DIR=str(tmp_path))  # the child's run cache: this one's
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(DURATION)], env=env, capture_output=True, text=True, timeout=600
    )
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("CHILD")), None)
    assert line is not None, out.stderr[-3000:]
    child = json.loads(line[5:])
    assert child["counts"]["loaded"] == 1 and child["counts"]["compiled"] == 0
    digest = hashlib.sha256(b"".join(np.asarray(a).tobytes() for a in jax.tree_util.tree_leaves(reference)))
    assert child["records"] == digest.hexdigest()
