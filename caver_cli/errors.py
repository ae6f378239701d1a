"""Errors a user can cause, each shown by the CLI as one line with the fix, exit status 2.

Everything that is the user's mistake (a bad file, option, config key or store) raises a
``CaverError`` subclass. Programming errors stay ordinary exceptions so they keep their traceback.
"""

from __future__ import annotations


class CaverError(Exception):
    """Base of every user-facing error: ``message`` names the problem, ``hint`` the fix."""

    exit_code = 2

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def one_line(self) -> str:
        """The single line the CLI prints."""
        text = self.message.rstrip(".")
        return f"{text}. {self.hint}" if self.hint else f"{text}."


class ConfigError(CaverError):
    """A config file, key, value or ``--set`` override is wrong."""


class StoreError(CaverError):
    """The sample store cannot be used as asked."""


class StoreNotFoundError(StoreError):
    """No store exists at the given path."""


class IncompatibleStoreError(StoreError):
    """The file is a store of another format, a newer schema, or another run's config."""


class CorruptStoreError(StoreError):
    """The file is not a readable store (truncated, empty, not HDF5)."""


class NotAStoreError(CorruptStoreError):
    """The file is no store at all (empty, not HDF5): the wrong path, not a damaged store."""


class StoreLockedError(StoreError):
    """Another process is writing to the store."""


class AudioError(CaverError):
    """An audio file or signal cannot be used (unreadable, empty, silent, NaN, too low a rate)."""


class NoImpactError(AudioError):
    """A recording holds no strike above the impact threshold: a failed impact."""


class SceneError(CaverError):
    """A scene file is invalid: names the file, the object and the problem."""


class MaterialError(CaverError):
    """A material or acoustic model is unknown or has impossible parameters."""


class RobotError(CaverError):
    """The robot adapter failed; the explore loop records these as failed attempts."""


class NotConnectedError(RobotError):
    """The adapter was used before ``connect()``."""


class MotionFault(RobotError):
    """The arm stopped or deviated while executing a path."""


class ToolFault(RobotError):
    """The impact tool or microphone failed during a strike."""


class PlanningError(CaverError):
    """No collision-free motion to a candidate; ``reason`` is what the store records."""

    def __init__(self, reason: str, message: str | None = None) -> None:
        super().__init__(message or f"planning failed: {reason}")
        self.reason = reason


class PerceptionError(CaverError):
    """A capture cannot be turned into candidates or features (no weights, no objects, bad masks)."""


class DatasetError(CaverError):
    """A dataset directory (ObjectFolder, test-set CSV, label file) is malformed."""


class EmptyMemoryError(CaverError):
    """The audiovisual memory holds no samples to retrieve from (no successful strikes yet)."""


class ClassifierError(CaverError):
    """A material classifier cannot be trained or used: no labelled strikes, a bad model file,
    features that do not match the model."""


class FitError(CaverError):
    """Distance weights cannot be fitted from the given samples (too few objects, samples or pairs)."""


class OutputError(CaverError):
    """A command cannot write where it was asked to: a folder, an unwritable place, a format it cannot
    produce, or a file it must not replace (a store, or one of the command's own inputs)."""
