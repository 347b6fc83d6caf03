"""Fuzz of the law contract's surface (issue 25): simulate's options for every loop kind,
the analysis on every law's run, the registry, a user's own reference and plant.

Each case ends as: clear (an error that names the argument or what the law claims),
handled (it ran), unclear (an error that names neither) or crash (anything else).

    python benchmarks/fuzz_law_contract.py
"""

import warnings
from functools import partial

import control as ct
import numpy as np

import adaptivebook as ab
from adaptivebook.core.errors import SimulationError
from adaptivebook.core.validation import InputError
from adaptivebook.laws.registry import LAWS, get, register
from adaptivebook.sim.simulator import example_loop

ODD = [None, True, "x", [1, 2, 3], np.nan, np.inf, -1, 0, 1e300, [np.nan], {}, (1.0,), 1j,
       b"b"]
EXPECTED = (InputError, ValueError, TypeError, KeyError, SimulationError)


def case(out, notes, name, f, words=()):
    try:
        f()
        out["handled"] += 1
    except EXPECTED as err:
        if not words or any(w in str(err) for w in words):
            out["clear"] += 1
        else:
            out["unclear"] += 1
            notes.append(f"unclear {name}: {type(err).__name__}: {str(err)[:160]}")
    except Exception as err:  # noqa: BLE001 - what the fuzz is for
        out["crash"] += 1
        notes.append(f"crash {name}: {type(err).__name__}: {str(err)[:160]}")


def main():
    warnings.simplefilter("ignore")
    out = {"clear": 0, "handled": 0, "unclear": 0, "crash": 0}
    notes = []
    run = partial(case, out, notes)
    loops = {lab: example_loop(lab) for lab in LAWS}
    sim = ab.simulate
    for lab, (loop, x0, _) in loops.items():
        for v in ODD:
            run(f"{lab} xr0={v!r}", partial(sim, loop, 0.2, x0, xr0=v), ("xr0", "reference"))
            run(f"{lab} theta_l={v!r}", partial(sim, loop, 0.2, x0, theta_l=v),
                ("theta_l", "l_theta", "no role"))
            run(f"{lab} b_l={v!r}", partial(sim, loop, 0.2, x0, b_l=v), ("b_l", "no role"))
            run(f"{lab} t0={v!r}", partial(sim, loop, 5.0, x0, t0=v), ("t0",))
            run(f"{lab} x0={v!r}", partial(sim, loop, 0.2, v), ("x0", "overflow"))
        res = sim(loop, 0.3, x0)
        said = ("claims no", "floor", "samples", lab, get(lab).title, "l_")
        for name in ("lyapunov", "dissipation", "envelope", "decay_rate", "state_norm",
                     "summary", "residual"):
            fn = getattr(ab.analysis, name)
            run(f"{lab} {name}", partial(fn, res), said)
            if name in ("lyapunov", "dissipation"):
                for v in ODD[:8]:
                    run(f"{lab} {name} l_theta={v!r}", partial(fn, res, l_theta=v),
                        ("l_theta", "no role", "theta_l", "claims no"))
                    run(f"{lab} {name} l_b={v!r}", partial(fn, res, l_b=v),
                        ("l_b", "no role", "b_l", "claims no"))
    for v in ODD + ["theorem1", "AC "]:
        run(f"get({v!r})", partial(get, v), ("unknown law",))
        run(f"example_loop({v!r})", partial(example_loop, v), ("unknown law",))
    run("register junk", partial(register, "x"), ("LawEntry",))
    run("register a duplicate", partial(register, get("AC")), ("registered",))
    loop, x0, _ = loops["exact"]
    ref = ct.ss([[0, 1], [-4, -4]], [[0], [4]], np.eye(3, 2), np.zeros((3, 1)), inputs=["r"],
                outputs=["yr", "yr_d1", "yr_d2"], name="myref")
    user_ref = ab.closed_loop(loop.plant, loop.controller, reference=ref,
                              command=ab.Constant(0.2))
    run("a user's LTI reference", partial(sim, user_ref, 0.5, x0))
    own = ct.nlsys(lambda t, x, u, p: -x + u, None, inputs=["u"], outputs=["x1", "x2"],
                   states=2, name="own")
    routed = ab.closed_loop(own, loops["Theorem2"][0].controller)
    run("a user's own plant", partial(sim, routed, 0.5, [0.1, 0.1]))
    print(out, sum(out.values()))
    for note in notes:
        print(note)


if __name__ == "__main__":
    main()
