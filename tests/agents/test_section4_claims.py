"""The paper's Section 4 results on the exact graph examples, 3 seeds x 2^17 frames
(docs/decisions.md "Section 4 protocol").

The protocol, the claims and the verdicts are `section4_runs`'s: "reaches" needs the mean final
over seeds >= V*_L - 0.05 and every seed's final near it; "falls short" needs the 95% interval's
high bound below V*_L - 0.05. An algorithm that learns nothing falls short everywhere, so each
"falls short" is asserted next to the claim that reaches on the same environment (the training is
shared): the environment is learnable under this protocol, and the shortfall is the algorithm's.
Each (algorithm, environment) trains once per session, about 30 s on a busy 2-core machine (ELF
twice that), so these run with -m slow; tests/agents/test_positive_controls.py holds the default
suite's training.
"""

import pytest

from section4_runs import REACHING_CLAIMS, SHORTFALL_CLAIMS, assert_falls_short, assert_reaches, train

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("section, env, algo", REACHING_CLAIMS)
def test_reaches_the_agent_optimal_value(section, env, algo):
    assert_reaches(train(algo, env))


@pytest.mark.parametrize("section, env, algo, reaching", SHORTFALL_CLAIMS)
def test_falls_short_where_another_algorithm_reaches(section, env, algo, reaching):
    assert_reaches(train(reaching, env))
    assert_falls_short(train(algo, env))
