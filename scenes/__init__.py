"""World -> scene layer: world model, generators, scanned worlds, MJCF scenes and distance fields."""
