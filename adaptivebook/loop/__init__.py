"""Blocks between plant and controller (actuators, sensors, noise).
"""
