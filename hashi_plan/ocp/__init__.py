"""Trajectory optimisation in CasADi, built from the robot model in ``robots/``."""
