"""Planners: RMP core, policies, learned networks at inference, registry."""
