"""``hubot rrd FILE.mcap``: a recording as a Rerun ``.rrd`` whose joint states are plottable series.

Rerun's own MCAP importer (the one ``rerun FILE.mcap`` uses) decodes the camera
(``foxglove.CompressedImage`` -> images), the log (``foxglove.Log`` -> text log) and transforms, but
keeps ``foxglove.JointStates`` as a Protobuf struct (measured in ``tests/tools/test_view_rerun.py``).
This runs that importer and adds Rerun lenses that turn each joint's measured and commanded
position into a ``Scalars`` series (``/joints/position/<joint>``, ``/joints/command/<joint>``).
Needs the ``rerun-sdk`` package (``pip install rerun-sdk==0.41.0``), which also brings the viewer.
"""
from __future__ import annotations

from pathlib import Path

from common.errors import HubotError
from hubot import mcap_io
from hubot.view import topics as t
from hubot.view.translate import JOINT_ORDER


def _lenses(rr, chunk, entity: str) -> list:
    """One lens per joint: the i-th JointState's position as a Scalars series at ``entity/<joint>``."""
    return [chunk.DeriveLens("foxglove.JointStates:message", output_entity=f"{entity}/{name}").to_component(
        rr.Scalars.descriptor_scalars(), chunk.Selector(f".joints[{i}].position"))
        for i, name in enumerate(JOINT_ORDER)]


def to_rrd(mcap_path: str | Path, rrd_path: str | Path) -> Path:
    """Convert a recording (RecordingError on a bad file); returns the ``.rrd`` path."""
    try:
        import rerun as rr
        from rerun import chunk
    except ImportError:
        raise HubotError("hubot rrd needs the rerun-sdk package: pip install rerun-sdk==0.41.0") from None
    src = mcap_io.check_file(mcap_path)
    out = Path(rrd_path).expanduser()
    stream = chunk.McapReader(src).stream()
    stream = stream.lenses(_lenses(rr, chunk, "/joints/position"), output_mode="forward_all",
                           content=t.JOINTS)
    stream = stream.lenses(_lenses(rr, chunk, "/joints/command"), output_mode="forward_all",
                           content=t.COMMANDS)
    try:
        stream.write_rrd(str(out), application_id="hubot", recording_id=src.stem)
    except Exception as err:  # Rerun's own errors (a damaged chunk, a full disk) as one line
        raise HubotError(f"cannot write {out}: {err}") from None
    return out
