"""Verification of plans in an independent physics engine."""
