"""adaptivebook: adaptive control with exponential convergence, as python-control IO systems.

It implements H. Ye, H. Wu, K. Zhao, Y. Song, *Adaptive Control with Global
Exponential Stability for Parameter-Varying Nonlinear Systems under Unknown
Control Gains*: exponential state scaling ``s_i = e^(lambda t) z_i`` inside
adaptive backstepping, congelation of variables for fast time-varying
``theta(t)``, and an enhanced Nussbaum gain for an unknown ``b(t)``.

Examples
--------
>>> import adaptivebook as ab
>>> loops = ab.paper.section5_loops()
>>> res = ab.simulate(loops["Theorem2"], tf=1.0, x0=ab.paper.X0)
>>> res.outputs.shape[0] == len(loops["Theorem2"].output_labels)
True
"""

from . import analysis, blocks, design, engine, mrac, nussbaum, paper, signals, tracking
from .controllers import (
    asymptotic_controller,
    controller_info,
    example_a_controller,
    example_b_controller,
    example_c_controller,
    initial_state,
    theorem1_controller,
    theorem2_controller,
)
from .design import BacksteppingDesign, derive
from .nussbaum import NussbaumFunction, NussbaumOverflowError, SinExp, SquareCos
from .signals import Constant, Custom, Signal, Switching, wingrock_b
from .simulate import SimulationError, closed_loop, loop_blocks, loop_parts, simulate
from .systems import StrictFeedback, scalar_system, wingrock_system

__version__ = "0.2.0"


def __getattr__(name):
    """``ab.figures`` is imported on first use: ``import adaptivebook`` loads no pyplot."""
    if name == "figures":
        import importlib

        return importlib.import_module(".figures", __name__)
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
