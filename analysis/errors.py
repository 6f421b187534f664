"""The errors `evogen-analyze` turns into one line on stderr, and their exit codes.

Bad input (exit 2): a file that is not a run log of this schema (runlog.RunLogError), a bad
logged config (config.ConfigError), a bad command line or an out-of-range request
(AnalysisError). A missing capability of this machine (exit 1): EnvironmentProblem.
"""

from __future__ import annotations


class AnalysisError(ValueError):
    """Bad input to an analysis (a range, a missing candidate); the message says what was
    expected and what was found."""


class UsageError(AnalysisError):
    """A bad command line (argparse's messages included), as one line."""


class EnvironmentProblem(RuntimeError):
    """This machine cannot do what was asked (no display, no offscreen OpenGL)."""


def bad_input_errors() -> tuple[type[BaseException], ...]:
    """The exception types that mean bad input."""
    from evogen_dist.config import ConfigError
    from evogen_dist.runlog import RunLogError

    return (AnalysisError, RunLogError, ConfigError)
