"""`igx bench`: how fast igx trains on this machine, side by side with Stable-Baselines3.

Every measurement runs in a fresh child process pinned to one core with one torch thread, as a
worker runs (``child``); the parent (``runner``) runs them one after another, takes medians of the
repetitions, forms the ratios and the Figure-2 projection (``projection``) and renders them
(``report``). What the children measure: env steps (``measure``), igx training and evaluation
(``training``), its updates on trained policies' rollouts (``trained``), SB3 PPO with igx's network
and hyperparameters (``sb3_baseline``), and where the time goes (``instrument``: igx's own timing
sections, `igx.agents.sections`, recorded in the measuring child; SB3's methods wrapped).

Nothing heavy is imported at package import, so `igx ls` does not pay for `igx bench`.
"""
