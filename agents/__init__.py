"""Policies for hazard-search: the MI-gradient reference controller, heuristics and PPO."""
