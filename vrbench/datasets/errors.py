"""The exceptions of :mod:`vrbench.datasets`; every message says what is wrong and what to do."""

from __future__ import annotations


class DatasetError(Exception):
    """Base class of every dataset problem (registration, loading, fetching)."""


class UnknownDatasetError(DatasetError, KeyError):
    """A dataset id that no registry entry has."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class DatasetCollisionError(DatasetError):
    """Two registrations of the same dataset id."""


class DatasetParamsError(DatasetError, ValueError):
    """Parameters that the dataset's parameter model rejects."""


class DatasetFileError(DatasetError, ValueError):
    """A data file that cannot be read as the volume it claims to be."""


class MissingDatasetError(DatasetError, FileNotFoundError):
    """A registered dataset whose file is not in the data directory."""


class ChecksumMismatchError(DatasetError):
    """File bytes whose SHA-512 differs from the registered one."""


class FetchError(DatasetError):
    """A download that failed (HTTP error, no network, unwritable data directory)."""
