#!/usr/bin/env python3
"""Fuzz of the law contract's new surface: simulate's new options, the registry, analysis on
every kind, FusedLoop on odd loops. Outcome per case: clear (an error naming the argument),
handled (ran), unclear (an error naming nothing), crash (not an adaptivebook/Value/Type error)."""
import warnings

import control as ct
import numpy as np

warnings.simplefilter("ignore")
import adaptivebook as ab
from adaptivebook.core.errors import SimulationError
from adaptivebook.core.validation import InputError
from adaptivebook.laws.registry import LAWS, get, register
from adaptivebook.sim.simulator import example_loop

out = {"clear": 0, "handled": 0, "unclear": 0, "crash": 0}
notes = []
def case(name, f, words=()):
    try:
        f(); out["handled"] += 1
    except (InputError, ValueError, TypeError, KeyError, SimulationError) as e:
        msg = str(e)
        if any(w in msg for w in words) or not words:
            out["clear"] += 1
        else:
            out["unclear"] += 1; notes.append(f"unclear {name}: {type(e).__name__}: {msg[:160]}")
    except Exception as e:
        out["crash"] += 1; notes.append(f"crash {name}: {type(e).__name__}: {str(e)[:160]}")
odd = [None, True, "x", [1, 2, 3], np.nan, np.inf, -1, 0, 1e300, [np.nan], {}, (1.0,), 1j, b"b"]
loops = {lab: example_loop(lab) for lab in LAWS}
for lab, (loop, x0, tf) in loops.items():
    for v in odd:
        case(f"{lab} xr0={v!r}", lambda: ab.simulate(loop, tf=0.2, x0=x0, xr0=v), ("xr0", "reference"))
        case(f"{lab} theta_l={v!r}", lambda: ab.simulate(loop, tf=0.2, x0=x0, theta_l=v), ("theta_l", "l_theta", "no role"))
        case(f"{lab} b_l={v!r}", lambda: ab.simulate(loop, tf=0.2, x0=x0, b_l=v), ("b_l", "no role"))
        case(f"{lab} t0={v!r}", lambda: ab.simulate(loop, tf=5.0, x0=x0, t0=v), ("t0",))
        case(f"{lab} x0={v!r}", lambda: ab.simulate(loop, tf=0.2, x0=v), ("x0",))
    res = ab.simulate(loop, tf=0.3, x0=x0)
    for fn in ("lyapunov", "dissipation", "envelope", "decay_rate", "state_norm", "summary", "residual"):
        case(f"{lab} {fn}", lambda: getattr(ab.analysis, fn)(res), ("claims no", "floor", "samples", lab, get(lab).title, "l_"))
        for v in odd[:8]:
            if fn in ("lyapunov", "dissipation"):
                case(f"{lab} {fn} l_theta={v!r}", lambda: getattr(ab.analysis, fn)(res, l_theta=v), ("l_theta", "no role", "theta_l"))
                case(f"{lab} {fn} l_b={v!r}", lambda: getattr(ab.analysis, fn)(res, l_b=v), ("l_b", "no role", "b_l"))
for v in odd + ["theorem1", "AC "]:
    case(f"get({v!r})", lambda: get(v), ("unknown law",))
    case(f"example_loop({v!r})", lambda: example_loop(v), ("unknown law",))
case("register junk", lambda: register("x"), ("LawEntry",))
case("register duplicate", lambda: register(get("AC")), ("registered",))
# a user's own python-control reference and plant
loop, x0, tf = loops["exact"]
user_ref = ct.ss([[0, 1], [-4, -4]], [[0], [4]], np.eye(3, 2), np.zeros((3, 1)), inputs=["r"], outputs=["yr", "yr_d1", "yr_d2"], name="myref")
case("user LTI reference", lambda: ab.simulate(ab.closed_loop(loop.plant, loop.controller, reference=user_ref, command=ab.Constant(0.2)), tf=0.5, x0=x0))
own = ct.nlsys(lambda t, x, u, p: -x + u, None, inputs=["u"], outputs=["x1", "x2"], states=2, name="own")
wing_ctrl = loops["Theorem2"][0].controller
case("user plant routed", lambda: ab.simulate(ab.closed_loop(own, wing_ctrl), tf=0.5, x0=[0.1, 0.1]))
print(out, sum(out.values()))
for n in notes[:25]: print(n)
