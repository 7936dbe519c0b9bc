"""The error types: bad user input (scenario, map, command-line value), and a
simulation that went wrong (a robot out of the map, a pheromone value out of range).

The CLI turns an InputError into a single line `error: FILE: FIELD: message` and
exit code 2; library code raises them and never prints.
"""

from __future__ import annotations

import difflib


class InputError(Exception):
    """Bad input that a user can fix: names the file (or flag) and the field."""

    def __init__(self, source: str | None, field: str | None, message: str):
        self.source = source
        self.field = field
        self.message = message
        super().__init__(self.line())

    def line(self) -> str:
        parts = [p for p in (self.source, self.field) if p]
        return ": ".join(parts + [self.message])


class SimulationError(RuntimeError):
    """A run that cannot go on (a numerical guard tripped); batches record it."""


def did_you_mean(word: str, choices) -> str:
    """' (did you mean "x"?)' for the closest choice, or '' when nothing is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f' (did you mean "{close[0]}"?)' if close else ""
