"""The one exception tree: every mistake a user can make derives from ``GespEvoError``.

The CLI catches the root only, prints the one-line message (it names the field or the file) and
exits with status 2, without a traceback. Each kind of misuse has its own class, so a library
caller can catch exactly the kind it can handle. Classes that were ``ValueError``s before the tree
existed keep ``ValueError`` as a second base, so ``except ValueError`` around them still works.

This module is the ground floor of the package: it imports nothing of the project, and every
layer may import it.
"""

from __future__ import annotations

__all__ = [
    "ArenaSpecError",
    "BodySpecError",
    "ClusterError",
    "ConfigError",
    "EncodingError",
    "GespEvoError",
    "LearnerError",
    "MissingExtraError",
    "PolicyShapeError",
    "StopperError",
    "StaleAttemptError",
    "StoreBusyError",
    "StoreError",
    "TerrainError",
]


class GespEvoError(Exception):
    """A mistake in what the user asked for, not a bug; the message says what and where."""


class ConfigError(GespEvoError):
    """An experiment or suite config, a ``--set`` override or a command-line argument is invalid,
    or asks for a combination the platform cannot run."""


class StoreError(GespEvoError):
    """A run store, a checkpoint or a stored record (a genome or body JSON, a replay source) is
    missing, unreadable, of a newer schema or not what its schema says, or lacks what the command
    needs."""


class StoreBusyError(StoreError):
    """A live process is writing the run or suite directory (it holds the writer claim); the
    message names that process (host, pid, since when). One writer per store."""


class StaleAttemptError(StoreError):
    """This process's attempt at a run was superseded: a newer attempt (a cell rescheduled on a
    cluster, a resume that took over a dead claim) writes the store now. The stale attempt
    stops and writes nothing more."""


class MissingExtraError(GespEvoError):
    """The config needs an optional dependency (an extra such as ray, mujoco or mario) that is not
    installed; the message says how to install it."""


class ClusterError(GespEvoError):
    """A suite cell could not be finished on a Ray cluster (its node or worker was lost more
    often than Ray retries); the same command again resumes it from its last shipped
    checkpoint."""


class StopperError(GespEvoError, ValueError):
    """A stopper was configured with invalid parameters."""


class BodySpecError(GespEvoError, ValueError):
    """A body specification is malformed (the message names the offending node and field)."""


class ArenaSpecError(GespEvoError, ValueError):
    """An arena file is malformed; the one-line message names the file and the field."""


class TerrainError(GespEvoError, ValueError):
    """A terrain file or terrain parameters are invalid (the message names file and field)."""


class EncodingError(GespEvoError, ValueError):
    """A genome dictionary is malformed (the message names the offending field)."""


class LearnerError(GespEvoError, ValueError):
    """A learner was misconfigured or driven out of order (the message says which)."""


class PolicyShapeError(GespEvoError, ValueError):
    """The parameter vector does not fit the policy."""
