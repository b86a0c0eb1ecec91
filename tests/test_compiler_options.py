"""``benchmarks.compiler_options``: one program compiled with XLA's defaults and with other
options, flown side by side.

The options must reach the compiler: with ``xla_cpu_use_fusion_emitters`` set to its
default value the two executables fly bit-identical histories, and set to false (XLA:CPU's
older elemental code generator) they differ at round-off on case 2 with PID (observed
6e-21 of the attitude's scale over 0.02 s, batch 4: a different instruction sequence for
the same operations). Were the options dropped, the second history would be
bit-identical too and the test would fail.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from benchmarks import compiler_options  # noqa: E402


@pytest.mark.parametrize(
    "text, expected",
    [
        ("xla_cpu_use_fusion_emitters=false", ("xla_cpu_use_fusion_emitters", False)),
        ("a=TRUE", ("a", True)),
        ("xla_backend_optimization_level=1", ("xla_backend_optimization_level", 1)),
        ("x=0.5", ("x", 0.5)),
        ("x=fast", ("x", "fast")),
    ],
)
def test_an_option_is_parsed_to_its_type(text, expected):
    assert compiler_options.parse_option(text) == expected


@pytest.mark.parametrize("text", ["no_equals", "=1"])
def test_an_option_without_a_name_and_value_is_refused(text):
    with pytest.raises(ValueError, match="NAME=VALUE"):
        compiler_options.parse_option(text)


def _compare(value: bool) -> dict:
    return compiler_options.compare_options(
        {"xla_cpu_use_fusion_emitters": value}, controller="pid", batch=4, duration_s=0.02, rounds=2
    )


def test_the_default_value_of_an_option_changes_nothing():
    r = _compare(True)
    assert r["bit_identical"] and r["attitude_max_difference_of_scale"] == 0.0
    assert r["default"]["completed"] == r["with_options"]["completed"] == 4
    assert r["speedup"] > 0 and r["compile_ratio"] > 0


def test_an_option_reaches_the_compiler():
    r = _compare(False)
    assert r["with_options"]["completed"] == 4
    assert not r["bit_identical"]
    assert 0.0 < r["attitude_max_difference_of_scale"] < 1e-12  # round-off on this stable PID loop


def test_the_command_refuses_an_option_xla_does_not_know(capsys):
    rc = compiler_options.main(
        ["--controller", "pid", "--batch", "4", "--duration", "0.02", "--rounds", "1", "--option", "xla_no_such=1"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "xla_no_such" in err and "XLA refused it" in err and "Traceback" not in err
