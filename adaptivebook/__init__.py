r"""adaptivebook: adaptive control with exponential convergence, as python-control IO systems.

It implements H. Ye, H. Wu, K. Zhao, Y. Song, *Adaptive Control with Global
Exponential Stability for Parameter-Varying Nonlinear Systems under Unknown
Control Gains*: exponential state scaling :math:`s_i = e^{\lambda t} z_i` inside
adaptive backstepping, congelation of variables for fast time-varying
:math:`\theta(t)`, and an enhanced Nussbaum gain for an unknown :math:`b(t)`.

Examples
--------
>>> import adaptivebook as ab
>>> loops = ab.paper.section5_loops()
>>> res = ab.simulate(loops["Theorem2"], tf=1.0, x0=ab.paper.X0)
>>> res.outputs.shape[0] == len(loops["Theorem2"].output_labels)
True
"""

import importlib as _importlib

#: the 0.2.0 modules and where each lives now: ``import adaptivebook.<old>`` gives the module
#: at its new place (a plain shim file of three lines each); ``adaptivebook.simulate`` is the
#: function, and importing it as a module says where the module went
MOVED = {
    "analysis": "evaluation.analysis", "cli": "apps.cli", "controllers": "laws.regulation",
    "design": "synthesis.design", "engine": "core.engine", "exercises": "apps.exercises",
    "figures": "apps.figures", "nussbaum": "model.nussbaum", "paper": "apps.paper",
    "signals": "model.signals", "studies": "apps.studies", "systems": "model.systems",
    "validation": "core.validation", "simulate": "sim.simulator",
}

from .apps import paper  # noqa: E402
from .core import engine  # noqa: E402
from .evaluation import analysis  # noqa: E402
from .laws import mrac, tracking  # noqa: E402
from .laws.regulation import (  # noqa: E402
    asymptotic_controller,
    controller_info,
    example_a_controller,
    example_b_controller,
    example_c_controller,
    initial_state,
    theorem1_controller,
    theorem2_controller,
)
from .model import blocks, nussbaum, signals  # noqa: E402
from .model.nussbaum import NussbaumFunction, NussbaumOverflowError, SinExp, SquareCos  # noqa: E402
from .model.signals import Constant, Custom, Signal, Switching, wingrock_b  # noqa: E402
from .model.systems import StrictFeedback, scalar_system, wingrock_system  # noqa: E402
from .sim.simulator import SimulationError, closed_loop, loop_blocks, loop_parts, simulate  # noqa: E402
from .synthesis import design  # noqa: E402
from .synthesis.design import BacksteppingDesign, derive  # noqa: E402

# the one simulator under the names of its 0.2 entry points for tracking and MRAC loops (true
# aliases: the laws' modules are below the simulator's floor, so the package sets them)
tracking.simulate_tracking = simulate
mrac.simulate_mrac = simulate


__version__ = "0.3.0"


def __getattr__(name):
    """``ab.figures`` (and every 0.2 module name, ``ab.controllers`` ...) imported on first
    use: ``import adaptivebook`` loads none of them it does not need."""
    if name in MOVED and name != "simulate":
        return _importlib.import_module(f".{MOVED[name]}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "StrictFeedback", "scalar_system", "wingrock_system",
    "Signal", "Constant", "Switching", "Custom", "wingrock_b",
    "NussbaumFunction", "SinExp", "SquareCos", "NussbaumOverflowError",
    "derive", "BacksteppingDesign",
    "theorem1_controller", "theorem2_controller", "asymptotic_controller",
    "example_a_controller", "example_b_controller", "example_c_controller",
    "controller_info", "initial_state",
    "closed_loop", "simulate", "SimulationError", "loop_parts", "loop_blocks",
    "analysis", "blocks", "design", "engine", "figures", "mrac", "nussbaum", "paper", "signals",
    "tracking",
]
