"""Trials under uncertainty: the paper's protocols in MuJoCo, the world drawn around the
planner's belief.

- :mod:`~hashi_plan.trials.draws`: the true item and pose of each trial;
- :mod:`~hashi_plan.trials.trial`: one trial, judged;
- :mod:`~hashi_plan.trials.closed`: a trial with the squeeze controller in the loop;
- :mod:`~hashi_plan.trials.run`: many, in parallel, summarised (``hashi-plan trials``).
"""

from hashi_plan.trials.draws import RANGES, TrialDraw, draw_trials
from hashi_plan.trials.run import TrialsSummary, run_trials
from hashi_plan.trials.trial import PROTOCOLS, TrialResult, run_trial

__all__ = [
    "PROTOCOLS",
    "RANGES",
    "TrialDraw",
    "TrialResult",
    "TrialsSummary",
    "draw_trials",
    "run_trial",
    "run_trials",
]
