"""Exceptions raised by sosh."""

from __future__ import annotations

__all__ = ["ConfigError", "UsageError"]


class ConfigError(ValueError):
    """A config value that is not allowed, or a config that does not parse.

    The same errors as for a TOML file: ``key`` is the dotted path of the value to blame
    (``"method[2].c"``, ``"graph.kind"``, a file's path when it cannot be read), ``message``
    says what is wrong and what is allowed, and ``str(err)`` is the one line the command line
    prints (``"method[2].c: ..."``).
    """

    def __init__(self, key: str, message: str, text: str | None = None) -> None:
        super().__init__(text if text is not None else f"{key}: {message}")
        #: Dotted config path of the value to blame.
        self.key = key
        #: What is wrong and what is allowed, without the key.
        self.message = message

    def __reduce__(self):  # keeps key and message through pickling (multiprocessing)
        return (type(self), (self.key, self.message, str(self)))


class UsageError(ValueError):
    """Input the command line would refuse with exit code 2 that is not a config value: an
    output folder holding files sosh did not write, a flag out of range, a shard folder that
    does not check out. The message names the flag, the folder or the file."""
