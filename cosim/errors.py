"""Which exceptions are the user's to fix (one-line message, exit 2)."""

from .fmu_instance import FmuError
from .fmus import BuildError
from .master import MasterError
from .scenario import ScenarioError
from .system import SystemDescriptionError

USER_ERRORS = (FmuError, BuildError, MasterError, ScenarioError, SystemDescriptionError)


class UsageError(ValueError):
    """Bad command-line value."""


def is_user_error(exc):
    return isinstance(exc, USER_ERRORS + (UsageError,))
