"""rlvsim's benchmark harness and its peers (JSBSim, a NumPy loop, SciPy's solve_ivp).

Run ``rlvsim bench [--json FILE] [--quick]`` or, from the repository root,
``python -m benchmarks``; see ``benchmarks.harness`` and docs/benchmarks.md.
"""
