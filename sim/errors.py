"""The one error type for bad user input: it names the file, the field and the problem."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input from a user-edited file or from the command line.

    The CLI turns it into one line on stderr and exit code 2, before any output is written.

    Parameters
    ----------
    source : str
        The file (or ``"command line"``) the bad value came from.
    field : str
        A dotted path to the field, e.g. ``"objects[2].azimuth_deg"``.
    problem : str
        What is wrong and what is allowed.
    """

    def __init__(self, source: str, field: str, problem: str):
        self.source = str(source)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.source}: {field}: {problem}")

    def __reduce__(self):
        # rebuilt from its three parts, so that it crosses to the main process from a
        # worker process as itself
        return type(self), (self.source, self.field, self.problem)
