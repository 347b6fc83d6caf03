"""What is controlled: strict-feedback plants, the time-varying signals theta(t) and b(t), and
the Nussbaum functions.
"""
