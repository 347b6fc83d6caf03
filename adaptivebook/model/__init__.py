"""What is controlled: strict-feedback plants, the time-varying signals theta(t) and b(t), the
Nussbaum functions, and the blocks (actuators, sensors, noise) a loop may put around the
plant.
"""
