"""Manipulation primitives: one package each (``grasp``, ``roll``, ``flip``) on a shared core.

``core`` holds what every primitive's optimal control problem is made of: the stick model
for the optimiser, constraint rows, parameters, prescribed motions, clearance distances, the
grasp scene, the solve drivers, plan rows and sequences of plans. A primitive's package holds
its problem (``problem.py``: options and ``build_*``), how it is solved (``solve.py``:
``plan_*``) and what only it needs.
"""
