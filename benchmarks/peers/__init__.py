"""Peers of rlvsim for the benchmarks: the same flights written with other tools.

* ``jsbsim``: JSBSim flying the paper's RLV (plant only);
* ``numpy_loop``: the case-1 CAFHC closed loop in NumPy with a Python loop per step;
* ``scipy_ivp``: the same closed loop with ``scipy.integrate.solve_ivp`` between samples.
"""
