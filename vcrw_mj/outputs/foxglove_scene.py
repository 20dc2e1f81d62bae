"""The walker as Foxglove 3D-panel messages (foxglove.FrameTransforms, foxglove.SceneUpdate).

Frames: ``world`` (z up, gravity down) -> ``slope`` (the paper's x-z plane: x down the
slope, z normal to it, tilted by phi about y) -> ``limb1`` .. ``limb4`` (origin at the
limb's centre, +z towards its B end, so the A foot is at z = -L; to follow the
walker, follow ``limb1`` by position) and, for VCRW3, ``upper_body`` (origin at the
hinge, +z along the link). The slope frame is constant: it is sent once a second,
with the limbs, feet and floor, which are fixed to their frames. The springs change
shape every sample, so they are a closed line in the slope frame of their own. When
the walk's extent is not known beforehand (a run logged as it is simulated), each
floor sent spans FOLLOW_FLOOR_M either side of the walker. On uneven ground the floor
is the profile: a band of triangles in the slope frame, FLOOR_WIDTH across, sampled
every TERRAIN_DRAW_DX over TERRAIN_FOLLOW_M either side of the walker (or over the
floor's extent when it is known).
"""
from __future__ import annotations

import math

import numpy as np
from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive,
                               FrameTransform, FrameTransforms, LinePrimitive,
                               LinePrimitiveLineType, Point3, Pose, Quaternion,
                               SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
                               TriangleListPrimitive, Vector3)

from reference_solver.params import SPRINGLESS_MODELS, Params

from . import wire

#: Drawing sizes [m]: limb bar diameter, foot ball diameter, spring line width,
#: floor thickness and width (along y). Visual only.
LIMB_DIAMETER = 0.02
FOOT_DIAMETER = 0.035
SPRING_WIDTH = 0.006
FLOOR_THICKNESS = 0.01
FLOOR_WIDTH = 0.6
#: Half length of a floor that follows the walker [m] (it is sent again every second).
FOLLOW_FLOOR_M = 20.0
#: Uneven ground: spacing of the drawn profile [m] (the ground is smooth on the scale of
#: its correlation length, 0.1 m by default), and the half length of a band that
#: follows the walker [m] (each band is a few hundred triangles, sent every second).
TERRAIN_DRAW_DX = 0.02
TERRAIN_FOLLOW_M = 3.0

#: Colours (r, g, b, a): cross frame 1, cross frame 2, upper body, springs, feet, floor.
FRAME_COLOURS = ((0.20, 0.45, 0.85, 1.0), (0.90, 0.50, 0.15, 1.0))
UPPER_BODY_COLOUR = (0.55, 0.30, 0.70, 1.0)
SPRING_COLOUR = (0.15, 0.70, 0.30, 1.0)
FOOT_COLOUR = (0.15, 0.15, 0.15, 1.0)
FLOOR_COLOUR = (0.75, 0.75, 0.72, 1.0)

LIMB_FRAMES = ("limb1", "limb2", "limb3", "limb4")


def stamp(t: float) -> Timestamp:
    ns = int(round(t * 1e9))
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _colour(rgba) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _about_y(angle: float) -> Quaternion:
    """Rotation by ``angle`` about +y: maps +z to (sin, 0, cos) and +x to (cos, 0, -sin),
    which is how the paper's clockwise angles and the slope tilt read in 3D."""
    return Quaternion(x=0.0, y=math.sin(angle / 2), z=0.0, w=math.cos(angle / 2))


def _pose(x: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=0.0, z=z), orientation=Quaternion(w=1.0))


class WalkerScene:
    """Builds the scene messages of one walker; ``q`` is the paper's coordinate vector.
    ``floor_x``: the floor's extent along x [m], or None for one that follows the
    walker. The per-sample messages (``transforms``, ``springs``) define what
    SceneBatch encodes many at a time; a log writes them through SceneBatch."""

    def __init__(self, model: str, p: Params, floor_x: tuple[float, float] | None,
                 terrain=None):
        self.model, self.p = model, p
        self.floor_x = floor_x
        self.terrain = None if terrain is None or terrain.flat else terrain
        self._origin = _pose()
        self._spring_colour = _colour(SPRING_COLOUR)
        self._shapes = self._body_shapes()

    def static_transforms(self, t: float) -> FrameTransforms:
        """world -> slope: constant, so sent with the bodies, not with every pose."""
        return FrameTransforms(transforms=[FrameTransform(
            timestamp=stamp(t), parent_frame_id="world", child_frame_id="slope",
            translation=Vector3(), rotation=_about_y(self.p.slope))])

    def transforms(self, t: float, q) -> FrameTransforms:
        """slope -> each limb (and the upper body) at one sample; q a sequence of floats."""
        ts = stamp(t)
        out = [FrameTransform(timestamp=ts, parent_frame_id="slope", child_frame_id=name,
                              translation=Vector3(x=q[3 * i], y=0.0, z=q[3 * i + 1]),
                              rotation=_about_y(q[3 * i + 2]))
               for i, name in enumerate(LIMB_FRAMES)]
        if self.model == "vcrw3":
            out.append(FrameTransform(
                timestamp=ts, parent_frame_id="slope", child_frame_id="upper_body",
                translation=Vector3(x=q[0], y=0.0, z=q[1]), rotation=_about_y(q[14])))
        return FrameTransforms(transforms=out)

    def bodies(self, t: float, x: float = 0.0) -> SceneUpdate:
        """Limbs with their feet, the upper body and the floor, each fixed to its frame
        (``x``: where the walker is, for a floor that follows it)."""
        ts = stamp(t)
        entities = [SceneEntity(timestamp=ts, frame_id=name, id=name, frame_locked=True,
                                **shapes) for name, shapes in self._shapes]
        entities.append(SceneEntity(timestamp=ts, frame_id="slope", id="floor",
                                    frame_locked=True, **self._floor(x)))
        return SceneUpdate(entities=entities)

    def _body_shapes(self) -> list[tuple[str, dict]]:
        """(frame, primitives) of the limbs and the upper body: the same in every
        bodies message, so made once."""
        p, shapes = self.p, []
        for i, name in enumerate(LIMB_FRAMES):
            colour = _colour(FRAME_COLOURS[i % 2])
            bar = CylinderPrimitive(pose=_pose(), color=colour,
                                    size=Vector3(x=LIMB_DIAMETER, y=LIMB_DIAMETER, z=2 * p.L),
                                    bottom_scale=1.0, top_scale=1.0)
            feet = [SpherePrimitive(pose=_pose(z=s * p.L), color=_colour(FOOT_COLOUR),
                                    size=Vector3(x=FOOT_DIAMETER, y=FOOT_DIAMETER,
                                                 z=FOOT_DIAMETER)) for s in (-1.0, 1.0)]
            shapes.append((name, {"cylinders": [bar], "spheres": feet}))
        if self.model == "vcrw3":
            link = CylinderPrimitive(pose=_pose(z=p.L5 / 2),
                                     color=_colour(UPPER_BODY_COLOUR),
                                     size=Vector3(x=LIMB_DIAMETER, y=LIMB_DIAMETER, z=p.L5),
                                     bottom_scale=1.0, top_scale=1.0)
            mass = SpherePrimitive(pose=_pose(z=p.d5), color=_colour(UPPER_BODY_COLOUR),
                                   size=Vector3(x=2 * FOOT_DIAMETER, y=2 * FOOT_DIAMETER,
                                                z=2 * FOOT_DIAMETER))
            shapes.append(("upper_body", {"cylinders": [link], "spheres": [mass]}))
        return shapes

    def _floor(self, x: float) -> dict:
        """The floor's primitives (``x``: where the walker is): a slab for the flat
        slope, the profile's band of triangles for uneven ground."""
        if self.terrain is None:
            x0, x1 = self.floor_x or (x - FOLLOW_FLOOR_M, x + FOLLOW_FLOOR_M)
            return {"cubes": [CubePrimitive(
                pose=_pose(x=(x0 + x1) / 2, z=-FLOOR_THICKNESS / 2),
                color=_colour(FLOOR_COLOUR),
                size=Vector3(x=x1 - x0, y=FLOOR_WIDTH, z=FLOOR_THICKNESS))]}
        lo, hi = self.terrain.extent
        x0, x1 = self.floor_x or (x - TERRAIN_FOLLOW_M, x + TERRAIN_FOLLOW_M)
        x0, x1 = max(x0, lo), min(x1, hi)
        n = max(2, int(math.ceil((x1 - x0) / TERRAIN_DRAW_DX)) + 1)
        xs = [x0 + (x1 - x0) * i / (n - 1) for i in range(n)]
        zs = self.terrain.height(xs).tolist()
        w = FLOOR_WIDTH / 2
        pts = []
        for i in range(n - 1):
            a, b = (xs[i], zs[i]), (xs[i + 1], zs[i + 1])
            corners = [Point3(x=a[0], y=-w, z=a[1]), Point3(x=b[0], y=-w, z=b[1]),
                       Point3(x=b[0], y=w, z=b[1]), Point3(x=a[0], y=w, z=a[1])]
            pts += [corners[0], corners[1], corners[2], corners[0], corners[2], corners[3]]
        return {"triangles": [TriangleListPrimitive(pose=_pose(), points=pts,
                                                    color=_colour(FLOOR_COLOUR))]}

    def springs(self, t: float, s) -> SceneUpdate:
        """The eight elements: they join neighbours in the ring (geometry.SPRINGS), so
        one closed line through the attachment points ``s`` (8 x [x, z] floats, ring
        order, as geometry.attachments gives them) draws them all. rw8 has none."""
        if self.model in SPRINGLESS_MODELS:
            return SceneUpdate(entities=[SceneEntity(timestamp=stamp(t), frame_id="slope",
                                                     id="springs")])
        pts = [Point3(x=x, y=0.0, z=z) for x, z in s]
        line = LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=self._origin,
                             thickness=SPRING_WIDTH, points=pts, color=self._spring_colour)
        return SceneUpdate(entities=[SceneEntity(timestamp=stamp(t), frame_id="slope",
                                                 id="springs", lines=[line])])


def nanoseconds(t: np.ndarray) -> np.ndarray:
    """Times [s] as whole nanoseconds, rounded as ``stamp`` rounds them."""
    return np.rint(np.asarray(t, float) * 1e9).astype(np.int64)


class SceneBatch:
    """The per-sample scene messages of many samples at once, written by compiled
    loops (encoders): byte for byte what foxglove-sdk writes for
    ``WalkerScene.transforms`` and ``WalkerScene.springs`` (tests/test_mcap_log.py
    checks it), at a fraction of the cost of building the message objects one by
    one. They come as mcap_writer.Messages, ready for the log's MCAP writer."""

    def __init__(self, scene: WalkerScene):
        self.model = scene.model
        frames = [(name, 3 * i, 3 * i + 1, 3 * i + 2) for i, name in enumerate(LIMB_FRAMES)]
        if self.model == "vcrw3":
            frames.append(("upper_body", 0, 1, 14))
        self._pose_cols = np.array([f[1:] for f in frames])          # x, z, angle
        children = [wire.field(3, wire.STRING, f[0]) for f in frames]
        self._children = np.frombuffer(b"".join(children), np.uint8)
        self._child_at = np.cumsum([0] + [len(c) for c in children])
        self._parent = np.frombuffer(wire.field(2, wire.STRING, "slope"), np.uint8)
        self._ident = np.frombuffer(wire.field(2, wire.STRING, "slope")
                                    + wire.field(3, wire.STRING, "springs"), np.uint8)
        # the springs' constant fields, as the SDK encodes them
        self._line_head = np.frombuffer(LinePrimitive(
            type=LinePrimitiveLineType.LineLoop, pose=scene._origin,
            thickness=SPRING_WIDTH, points=[]).encode(), np.uint8)
        self._line_tail = np.frombuffer(LinePrimitive(color=scene._spring_colour).encode(),
                                        np.uint8)

    def transforms(self, t: np.ndarray, q: np.ndarray):
        """Encoded ``WalkerScene.transforms(t[i], q[i])`` for every row."""
        from .encoders import frame_transforms
        from .mcap_writer import HEAD, Messages
        pose = np.ascontiguousarray(np.asarray(q, float)[:, self._pose_cols])
        return Messages(*frame_transforms(nanoseconds(t), pose, self._parent,
                                          self._children, self._child_at, HEAD))

    def springs(self, t: np.ndarray, ends: np.ndarray):
        """Encoded ``WalkerScene.springs(t[i], ends[i])`` for every row (ends: n x 8 x
        [x, z])."""
        from .encoders import line_updates
        from .mcap_writer import HEAD, Messages
        points = np.ascontiguousarray(ends, dtype=float)
        return Messages(*line_updates(nanoseconds(t), points, self._ident, self._line_head,
                                      self._line_tail, HEAD,
                                      self.model not in SPRINGLESS_MODELS))
