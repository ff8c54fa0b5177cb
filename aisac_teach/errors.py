"""Errors of the kit."""

__all__ = ["InfeasibleError"]


class InfeasibleError(ValueError):
    """A slot (or a trajectory) whose QoS constraints cannot be met, or were not met.

    Attributes
    ----------
    violations : tuple of str
        One human-readable line per failed constraint, each starting with the
        paper's label, e.g. ``"(P1c) echo-free UL SINR of UE 2: ..."``.
    certified : bool or None
        ``True``: no feasible point exists, proven by ``certificate`` (e.g. the
        least power meeting the DL QoS exceeds P_max, the best UL combiner misses
        the UL floor, or the sensing SINR bound with every watt on one sensing
        direction is below the threshold).  ``False``: the method found no
        feasible point but did not prove that none exists ("not found").
        ``None``: not said (callers that predate the distinction).
    certificate : str
        What proves infeasibility, or why the search stopped.
    """

    def __init__(self, violations, message=None, *, certified=None, certificate=""):
        self.violations = tuple(violations)
        self.certified = certified
        self.certificate = certificate
        if message is None:
            head = {True: "infeasible (certified", False: "no feasible point found (not certified",
                    None: "infeasible"}[certified]
            if certified is not None:
                head += f": {certificate})" if certificate else ")"
            message = head + ": " + "; ".join(self.violations)
        super().__init__(message)
