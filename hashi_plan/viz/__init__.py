"""Seeing plans and runs: meshcat playback, static HTML, plots.

Never imported by ``hashi_plan`` itself: import ``hashi_plan.viz`` (or its modules) where
pictures are wanted. matplotlib and meshcat are imported only by the functions that draw.
"""
