"""The exceptions of the rbcflow package (the command line's exit codes as types)."""
import re


class Error(Exception):
    """An rbcflow error; `message` is the command line's text."""

    def __init__(self, message):
        super().__init__(message)
        self.message = message


class CaseError(Error, ValueError):
    """Bad input (exit code 2): `file` and `key` name where, when the message says."""

    def __init__(self, message):
        super().__init__(message)
        m = re.search(r"key '([^']+)'", message)
        self.key = m.group(1) if m else None
        m = re.match(r"(?:error: )?([^:\s]+\.toml)", message)
        self.file = m.group(1) if m else None


class RunError(Error, RuntimeError):
    """A run that failed at run time (exit code 1)."""


class UnstableRunError(RunError):
    """A numerically unstable run (exit code 3): it stopped and kept its last good state."""


def from_exit(code, message):
    """The exception for an rbcflow exit code, or None for success."""
    if code == 0:
        return None
    if code == 2:
        return CaseError(message)
    if code == 3:
        return UnstableRunError(message)
    return RunError(message)
