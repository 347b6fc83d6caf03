"""``adaptivebook.simulate`` is the function (``ab.simulate``), not a module.

In 0.2 it was also a module; a module path that hands back a function is a trap, so
importing it says where everything went.
"""

raise ImportError(
    "adaptivebook.simulate is the function ab.simulate; the module of 0.2 is now "
    "adaptivebook.sim.simulator (closed_loop, simulate, loop_parts, ...): "
    "'from adaptivebook.sim.simulator import closed_loop'")
