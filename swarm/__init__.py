"""What a robot is: control law, dynamics, random search, the agent."""

import world.numba_cache  # noqa: F401  (must precede every compiled function)
