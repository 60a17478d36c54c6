"""What every policy implements, and what it may know: :class:`Policy`, :class:`BatchedPolicy`
(and :class:`ObservingBatchedPolicy`), :class:`PolicyContext` and :func:`context_of`, defined
in :mod:`orca_env.env.policy` and re-exported here."""

from orca_env.env.policy import (
    BatchedPolicy,
    ObservingBatchedPolicy,
    Policy,
    PolicyContext,
    context_of,
)

__all__ = ["BatchedPolicy", "ObservingBatchedPolicy", "Policy", "PolicyContext", "context_of"]
