"""CiA 402 over CANopen beside the Hubot protocol: the drive profile's state machine, objects and master.

``joint_drive.eds`` describes one joint drive; ``states`` is the state machine both ends use;
``objects`` holds the COB-IDs, object indices and PDO layouts; ``master`` runs the drives from the
motion process. The sim's drives are in ``sim/cia402_drive.py``. docs/can.md, "CiA 402 drives".
"""
from common.errors import HubotError


class Cia402Error(HubotError):
    """A CiA 402 drive could not be configured, enabled or reached."""
