"""What every policy implements, and what it may know: :class:`Policy`, :class:`PolicyContext`
and :func:`context_of`, defined in :mod:`orca_env.env.policy` and re-exported here."""

from orca_env.env.policy import Policy, PolicyContext, context_of

__all__ = ["Policy", "PolicyContext", "context_of"]
