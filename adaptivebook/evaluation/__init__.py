"""What a run shows: Lyapunov functions, the dissipation inequality, envelopes, decay rates and
summaries, for every law through its own terms.
"""
