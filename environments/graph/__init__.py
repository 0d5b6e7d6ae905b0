"""The toy graph examples of the paper (Figure 1 and Appendix E) as gymnasium and vectorised envs."""

from environments.graph.env import GraphExampleEnv
from environments.graph.examples import EXAMPLES, GraphExample, get_example
from environments.graph.vector import GraphVecEnv

__all__ = ["EXAMPLES", "GraphExample", "GraphExampleEnv", "GraphVecEnv", "get_example"]
