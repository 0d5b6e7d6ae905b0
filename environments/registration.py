"""Registers every family's gymnasium ids once (idempotent)."""

_done = False


def register_all() -> None:
    global _done
    if _done:
        return
    from environments.minigrid.registration import register as register_minigrid
    from environments.graph.registration import register as register_graph

    register_minigrid()
    register_graph()
    _done = True
