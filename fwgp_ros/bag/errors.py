"""Exceptions named for what is wrong with a bag; each message is one line a user can act on."""


class BagError(Exception):
    """A bag cannot be written or read as asked."""


class MissingMetadataError(BagError):
    """The bag folder has no metadata.yaml (a recorder that was killed never wrote it)."""


class EmptyBagError(BagError):
    """The bag file is empty or the bag holds no messages."""


class TruncatedBagError(BagError):
    """The MCAP file ends early: its summary and end magic are missing."""


class CorruptBagError(BagError):
    """The bag's bytes or metadata are not what the MCAP and rosbag2 formats say."""


class UnknownTypeError(BagError):
    """A message type is not installed: no definition or no Python class for it."""
