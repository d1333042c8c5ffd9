"""Exception tree of manipctl.

An *answer* is never an error: a certificate that does not hold is returned as
``Certificate(holds=False, ...)`` and a diverging run as ``SimResult(status="diverged")``.
Errors are for inputs that cannot be processed and for internal failures.

Every class pickles (``pickle.loads(pickle.dumps(e))`` has the same type, message, arguments and
fields), so errors raised in worker processes (campaigns on Dask) reach the caller intact.
"""

from __future__ import annotations

__all__ = [
    "ManipctlError",
    "RobotFileError",
    "ConfigError",
    "ScenarioFieldError",
    "DesignError",
    "SimulationError",
]


class ManipctlError(Exception):
    """Base class of every error raised by manipctl.

    Pickles as ``(type, args, attributes)``: the constructor is called again with the original
    arguments, then the instance attributes (``__dict__``) are restored.
    """

    def _init_args(self) -> tuple:
        """The positional arguments that rebuild this error (default: ``self.args``)."""
        return tuple(self.args)

    def __reduce__(self):
        return (type(self), self._init_args(), dict(self.__dict__) or None)


class RobotFileError(ManipctlError, ValueError):
    """A robot description is invalid.

    Parameters
    ----------
    source
        The file (or catalog name) the description came from.
    problems
        One human-readable line per problem, each naming the field path and the value.
    """

    def __init__(self, source: str, problems: list[str]):
        self.source = str(source)
        self.problems = list(problems)
        super().__init__("\n".join(f"{self.source}: {p}" for p in self.problems))

    def _init_args(self) -> tuple:
        return (self.source, list(self.problems))


class ConfigError(ManipctlError, ValueError):
    """A study, campaign, scenario or command-line option is invalid."""


class ScenarioFieldError(ConfigError):
    """A scenario field is invalid: ``field`` names it, ``rule`` says what it must be (with ``(got <value>)``).

    The message is ``scenario: <field>: <rule>``; the study and campaign parsers write the same problem
    under their own field path (``cases.x.scenario.<field>: <rule>``, ``simulation.<field>: <rule>``) and the
    command line under the option's name.
    """

    def __init__(self, field: str, rule: str):
        self.field = str(field)
        self.rule = str(rule)
        super().__init__(f"scenario: {self.field}: {self.rule}")

    def _init_args(self) -> tuple:
        return (self.field, self.rule)


class DesignError(ManipctlError):
    """A controller design cannot be built (e.g. b_min <= 0, no stabilising gain)."""


class SimulationError(ManipctlError, RuntimeError):
    """The simulator itself failed (not a diverging run, which is a result)."""
