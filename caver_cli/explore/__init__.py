"""Curious exploration: the policies and the resumable loop that builds a run's store."""
