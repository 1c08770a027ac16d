"""Errors a user can cause. The CLI turns these into one message and exit 2;
anything else is a bug and keeps its traceback."""

__all__ = ["SimulationDiverged", "SpecError", "UserError"]


class UserError(Exception):
    """A problem with the user's input: bad spec, missing file, ..."""


class SpecError(UserError, ValueError):
    """A spec file that cannot be read or does not validate (also a ``ValueError``,
    as pydantic's own validation errors are)."""


class SimulationDiverged(UserError):
    """The integration left the physical domain.

    Parameters
    ----------
    time_s : float
        Time of the step that failed, s.
    state : str
        Name of the offending state.
    value : float
        Its value at that step (may be nan).
    reason : str
        What limit was broken, as the message continues "state <state> ..." (``is not finite``).
    last_state : dict of str to float
        The last good state, each value by its state's name (in SI); the message lists it.

    Attributes
    ----------
    time_s : float
        Time of the step that failed.
    state : str
        Name of the offending state.
    value : float
        Its value at that step (may be nan).
    reason : str
        What limit was broken.
    last_state : dict of str to float
        The last good state by name.
    """

    def __init__(self, time_s, state, value, reason, last_state):
        self.time_s = time_s
        self.state = state
        self.value = value
        self.reason = reason
        self.last_state = last_state
        described = ", ".join(f"{k}={v:.6g}" for k, v in last_state.items())
        super().__init__(
            f"simulation diverged at t = {time_s:.6g} s: state {state} {reason} "
            f"(value {value:.6g}); last good state: {described}. "
            "Try a smaller solver.step_s, or check the circuit parameters."
        )
