"""Simulation: the right-hand-side back ends (fused graph, routed, generic), the SciPy and
SUNDIALS integrators, true-peak sampling and :func:`simulate`.
"""
