"""The project's exception tree: one base class, one subclass per boundary."""


class HubotError(Exception):
    """Base class of every error this project raises on purpose."""


class ConfigError(HubotError):
    """A config file, environment variable or command-line value is not allowed."""


class MessageError(HubotError):
    """A Zenoh payload does not match its contract."""


class CanFrameError(HubotError):
    """A CAN frame does not decode with the DBC or breaks its limits."""


class BusError(HubotError):
    """A CAN bus or Zenoh session could not be opened or has failed."""


class KnowledgeBaseError(HubotError):
    """The knowledge base file is corrupt, newer than this code, or unwritable."""
