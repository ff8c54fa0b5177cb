"""Errors of the kit."""

__all__ = ["InfeasibleError"]


class InfeasibleError(ValueError):
    """A slot (or a trajectory) whose QoS constraints cannot be met.

    ``violations`` holds one human-readable line per failed constraint, each
    starting with the paper's label, e.g. ``"(P1c) echo-free UL SINR of UE 2: ..."``.
    """

    def __init__(self, violations, message=None):
        self.violations = tuple(violations)
        text = message or "infeasible: " + "; ".join(self.violations)
        super().__init__(text)
