"""Learning to track: the ideal engine's worlds as a batched and a PettingZoo environment (docs/rl.md)."""
