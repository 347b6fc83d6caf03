"""How loops are integrated, knowing no law: the right-hand-side back ends (fused graph,
generic), the segment integrator over SciPy, the compiled SUNDIALS back end, and true-peak
sampling.
"""
