"""Golden trajectories: the pinned runs, their step-by-step references (data/) and the generator that writes them."""
