"""Which limit makes a problem impossible: the elastic re-solve's verdict.

A primitive that fails re-solves an elastic twin of its problem, one non-negative slack per
limit family, heavily penalised, so that it always has a solution; the slacks that stay
positive say by how much each limit would have to give. The grasp and the flip name the
binding one the same way, here.
"""

from __future__ import annotations

from collections.abc import Mapping

#: A slack below this share of its limit is the solver's round-off, not a binding limit.
NUMERICAL_SLACK = 1e-6


def binding_limit(slack: Mapping[str, float], limits: Mapping[str, float]) -> str | None:
    """The family whose slack is the largest share of its limit, or ``None`` if every slack
    is below :data:`NUMERICAL_SLACK` of its limit (the limits allow a solution: the original
    failure was numerical).

    Args:
        slack: each family's slack after the elastic solve [its limit's unit].
        limits: each family's limit [the same units], positive.
    """
    name = max(slack, key=lambda family: slack[family] / limits[family])
    return None if slack[name] <= NUMERICAL_SLACK * limits[name] else name
