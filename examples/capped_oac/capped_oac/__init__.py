"""Capped OAC: OAC's optimistic mean shift (eq. 3.8), capped in the action space.

OAC moves the pre-tanh mean by sqrt(2 delta) in the target's metric whatever the critics say, so
for a large delta its squashed actions sit at the bounds (the thesis's point). Capped OAC keeps
OAC's direction and its KL bound, and moves the squashed action tanh(mu) by at most `cap` in each
dimension: a researcher's guess at a cheaper cure than NGOAC's natural-gradient step.

This module is the declaration only, and imports no torch: the platform reads it when it plans a
sweep, and imports the function (capped_oac.step:explore) only where a run trains."""

from agents.schema import Parameter, Strategy

STRATEGY = Strategy(
    name="capped_oac",
    title="Capped-OAC",
    explore="capped_oac.step:explore",
    grid_param="cap",
    parameters=(Parameter("cap", 0.25, "largest shift of the exploration action from the target's, per dimension"),),
)
