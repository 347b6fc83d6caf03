"""What a run shows: Lyapunov functions, the dissipation inequality, envelopes, decay rates and
the result types.
"""
