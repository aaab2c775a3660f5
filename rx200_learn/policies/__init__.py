"""Policies: the Policy protocol (reset(seed), select_action(obs) -> action (6,)) and adapters."""

from rx200_learn.policies.base import Policy

__all__ = ["Policy"]
