"""Registers every family's gymnasium ids once (idempotent)."""

_done = False


def register_all() -> None:
    global _done
    if _done:
        return
    from environments.minigrid.registration import register as register_minigrid
    from environments.graph.registration import register as register_graph
    from environments.vizdoom.registration import register as register_vizdoom

    register_minigrid()
    register_graph()
    register_vizdoom()
    _done = True
