"""Registered bandit environments: synthetic, table, live, logged."""
