"""What the world is: configuration, streams, targets, network model, engines, broker."""

import world.numba_cache  # noqa: F401  (must precede every compiled function)
