"""What a batch-minor (struct-of-arrays) model would gain on XLA:CPU, measured on a toy.

    python -m benchmarks.struct_of_arrays [--steps 500] [--batches 64,256,1024]

The engine's model works on (3,) vectors and (3, 3) matrices (``rlvsim.linalg3``); under
``jax.vmap`` they become (B, 3) and (B, 3, 3) arrays with the batch as the major axis, and
every kernel XLA:CPU emits loops over the short vector axis innermost. The same arithmetic
written on components makes every array a contiguous (B,) stream, which XLA vectorises
over the batch. This toy is one rigid-body-like right-hand side (a 3-2-1 direction-cosine
matrix and Euler kinematics from sines, cosines and a tangent, gravity in body axes,
airspeed, angle of attack and sideslip, a quadratic drag polar, Euler's equations with
their gyroscopic term, the velocity's transport term) integrated by RK4 in a ``lax.scan``,
in three forms:

* ``vectors``: written with ``rlvsim.linalg3`` and ``rlvsim.dynamics.rotations`` on (3,)
  vectors, batched by ``vmap`` (what the engine does);
* ``components``: the same arithmetic on the nine state components as scalars, batched by
  ``vmap`` over the same (B, 9) state: components inside, the carry laid out as before;
* ``components, batch-minor carry``: the same on a (9, B) state, no ``vmap``.

The component form repeats the vector form's arithmetic operation for operation (the
zeros of the matrices included), so the difference is only in how XLA lays the work out;
the largest difference between the forms' results is reported.
This measures the lever the engine has not taken (docs/benchmarks.md, "Levers measured
alone and not kept"), not the engine itself.
"""

from __future__ import annotations

import argparse
from functools import partial

import numpy as np

from benchmarks.common import alternating

DT = 1e-3  # s, the RK4 step


def _vectors(x):
    import jax.numpy as jnp

    from rlvsim import linalg3 as la
    from rlvsim.dynamics.rotations import dcm_from_euler, euler_kinematics_matrix

    att, w, v = x[0:3], x[3:6], x[6:9]
    g = la.mv(dcm_from_euler(att[0], att[1], att[2]), jnp.array([0.0, 0.0, 9.81]))
    speed = la.norm(v)
    alpha, beta = jnp.arctan2(v[2], v[0]), jnp.arcsin(v[1] / speed)
    q = 0.5 * 1.2 * speed * speed
    force = q * jnp.stack([-0.02 - 0.1 * alpha * alpha, 0.05 * beta, -0.8 * alpha])
    moment = q * jnp.stack([-0.01 * beta - 0.1 * w[0], -0.2 * alpha - 0.3 * w[1], 0.02 * beta - 0.1 * w[2]])
    inertia = jnp.diag(jnp.array([1.0, 2.0, 3.0]))
    w_dot = la.mv(inertia, moment - la.cross(w, la.mv(inertia, w))) * 1e-3
    v_dot = force * 1e-3 + g - la.cross(w, v)
    return jnp.concatenate([la.mv(euler_kinematics_matrix(att[0], att[1]), w), w_dot, v_dot])


def _components(x):
    """``_vectors``' arithmetic, operation for operation, on the components: every entry of
    the direction-cosine and kinematics matrices and every product of a matrix-vector
    product, the zeros of the diagonal inertia and of gravity's vector included."""
    import jax.numpy as jnp

    r, p, y, w0, w1, w2, v0, v1, v2 = (x[i] for i in range(9))
    cf, sf, ct, st, cp, sp = jnp.cos(r), jnp.sin(r), jnp.cos(p), jnp.sin(p), jnp.cos(y), jnp.sin(y)
    dcm = (
        (ct * cp, ct * sp, -st),
        (sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct),
        (cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct),
    )

    def mv(m, v):
        return tuple(m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3))

    def cross(a, b):
        return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

    g = mv(dcm, (0.0, 0.0, 9.81))
    speed = jnp.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    alpha, beta = jnp.arctan2(v2, v0), jnp.arcsin(v1 / speed)
    q = 0.5 * 1.2 * speed * speed
    force = (q * (-0.02 - 0.1 * alpha * alpha), q * (0.05 * beta), q * (-0.8 * alpha))
    moment = (q * (-0.01 * beta - 0.1 * w0), q * (-0.2 * alpha - 0.3 * w1), q * (0.02 * beta - 0.1 * w2))
    inertia = ((1.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 3.0))
    w = (w0, w1, w2)
    c = cross(w, mv(inertia, w))
    w_dot = mv(inertia, tuple(moment[i] - c[i] for i in range(3)))
    k = cross(w, (v0, v1, v2))
    tt, sec = jnp.tan(p), 1.0 / ct
    kinematics = ((1.0, sf * tt, cf * tt), (0.0, cf, -sf), (0.0, sf * sec, cf * sec))
    att_dot = mv(kinematics, w)
    return jnp.stack([*att_dot, *(wd * 1e-3 for wd in w_dot), *(force[i] * 1e-3 + g[i] - k[i] for i in range(3))])


def _rk4(f, x):
    k1 = f(x)
    k2 = f(x + 0.5 * DT * k1)
    k3 = f(x + 0.5 * DT * k2)
    k4 = f(x + DT * k3)
    return x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def programs(steps: int) -> dict:
    """The three forms as functions of the batch's state: (B, 9), (B, 9) and (9, B)."""
    import jax

    def scanned(one_step):
        return lambda x: jax.lax.scan(lambda c, _: (one_step(c), None), x, None, length=steps)[0]

    return {
        "vectors": scanned(jax.vmap(lambda x: _rk4(_vectors, x))),
        "components": scanned(jax.vmap(lambda x: _rk4(_components, x))),
        "components, batch-minor carry": scanned(lambda x: _rk4(_components, x)),
    }


def initial_states(batch: int, seed: int = 0) -> np.ndarray:
    """(B, 9): attitudes of 0.1 rad, body rates of 0.01 rad/s, velocities about (100, 1, 5) m/s."""
    rng = np.random.default_rng(seed)
    return np.concatenate(
        [rng.normal(0, 0.1, (batch, 3)), rng.normal(0, 0.01, (batch, 3)), np.tile([100.0, 1.0, 5.0], (batch, 1))],
        axis=1,
    )


def measure(batch: int, steps: int = 500, rounds: int = 6) -> dict:
    """Each form's best time per run-step over ``rounds`` alternated calls (ns), its speed-up
    over ``vectors``, and its largest difference from ``vectors`` relative to the state's scale."""
    import jax
    import jax.numpy as jnp

    x = initial_states(batch)
    inputs = {"vectors": x, "components": x, "components, batch-minor carry": x.T.copy()}
    compiled, finals = {}, {}
    for name, fn in programs(steps).items():
        arg = jnp.asarray(inputs[name])
        compiled[name] = jax.jit(fn).lower(arg).compile()
        out = np.asarray(compiled[name](arg))
        finals[name] = out.T if name == "components, batch-minor carry" else out
    args = {name: jnp.asarray(inputs[name]) for name in compiled}
    times = alternating({name: partial(c, args[name]) for name, c in compiled.items()}, rounds)
    best = {name: min(t) for name, t in times.items()}
    scale = float(np.max(np.abs(finals["vectors"])))
    return {
        name: {
            "ns_per_run_step": best[name] / (steps * batch) * 1e9,
            "speedup": best["vectors"] / best[name],
            "difference_of_scale": float(np.max(np.abs(finals[name] - finals["vectors"]))) / scale,
        }
        for name in compiled
    }


def main(argv: list[str] | None = None) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(prog="python -m benchmarks.struct_of_arrays", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--batches", default="64,256,1024", help="comma-separated batch sizes")
    ap.add_argument("--rounds", type=int, default=6)
    args = ap.parse_args(argv)
    for batch in (int(b) for b in args.batches.split(",")):
        for name, r in measure(batch, args.steps, args.rounds).items():
            print(
                f"batch {batch:5d}  {name:30s} {r['ns_per_run_step']:8.1f} ns per run-step  "
                f"speed-up {r['speedup']:.2f}  difference {r['difference_of_scale']:.1e} of scale"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
