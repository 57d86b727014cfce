"""Loop closures declared in the URDF.

URDF describes trees. HASHI's linkages close four loops, declared in the URDF file itself as
namespaced elements that standard URDF parsers skip::

    <robot xmlns:hashi="urn:hashi-plan:urdf:1" ...>
      <hashi:loop_closure name="s0_pitch_loop" type="point">
        <hashi:frame link="s0_pitch_linkage_end"/>
        <hashi:frame link="s0_pitch_backend"/>
      </hashi:loop_closure>

``type="point"`` means the origins of the two frames coincide (a ball joint): three scalar
constraints. This module reads them; nothing else in the library names a loop.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from hashi_plan.errors import ConfigError

LOOP_NS = "urn:hashi-plan:urdf:1"
LOOP_TYPES = ("point",)


@dataclass(frozen=True)
class LoopClosure:
    """One declared loop closure.

    Attributes:
        name: closure name, e.g. ``"s0_pitch_loop"``.
        kind: constraint type; ``"point"``: the two frame origins coincide.
        frame1: link whose origin is the first point (the linkage end).
        frame2: link whose origin is the second point (the backend attachment).
    """

    name: str
    kind: str
    frame1: str
    frame2: str


def read_loop_closures(urdf: str | Path) -> tuple[LoopClosure, ...]:
    """Read the loop closures of a URDF file.

    Raises:
        ConfigError: the file cannot be parsed, a closure is malformed, or a frame it names is
            not a link of the file.
    """
    path = Path(urdf)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise ConfigError(f"cannot read URDF {path}: {err}") from err
    links = {link.get("name") for link in root.iter("link")}
    closures = []
    for element in root.iter(f"{{{LOOP_NS}}}loop_closure"):
        name = element.get("name", "")
        kind = element.get("type", "")
        if kind not in LOOP_TYPES:
            raise ConfigError(f"{path}: loop {name!r} has type {kind!r}; valid: {LOOP_TYPES}")
        frames = [f.get("link", "") for f in element.findall(f"{{{LOOP_NS}}}frame")]
        if len(frames) != 2:
            raise ConfigError(f"{path}: loop {name!r} must name exactly two frames, got {frames}")
        for frame in frames:
            if frame not in links:
                raise ConfigError(f"{path}: loop {name!r} names {frame!r}, which is not a link")
        closures.append(LoopClosure(name=name, kind=kind, frame1=frames[0], frame2=frames[1]))
    return tuple(closures)
