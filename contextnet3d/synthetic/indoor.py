"""Seeded indoor rooms with the 13 S3DIS classes, as a scanner would see them.

A room is a floor, a ceiling and four walls with doors (slabs recessed a few
centimetres, with frames and handles), windows (sparse glass set back into the
wall, reveals, frames and sills) and boards (thin panels a couple of centimetres
proud, with a pen tray) set into them; beams under the ceiling and columns against
the walls; tables with their legs, chairs (four-legged or on an office star base)
facing them, sofas, bookcases with shelves and books, and clutter of many sizes and
poses: things on the tables, bins and boxes on the floor, pictures and radiators on
the walls, lamps under the ceiling.

What makes it not trivially separable:

- Colour overlaps between classes: every class draws its material from a palette
  the others share (white walls, boards, ceilings, doors and window frames; wooden
  tables, doors, floors and bookcases; dark or fabric chairs and sofas), with a
  per-instance shift and per-point noise, so colour alone cannot tell them apart.
- Geometry decides at short range: a board or a picture is a panel 2 cm proud of
  the wall, a door a slab 5 cm set back, a window sparse glass 12 cm back; chairs,
  tables and sofas differ in their heights and shapes.
- A scanner's faults: 4 mm Gaussian noise, a density that falls with the distance
  to the two scan positions, and occlusion shadows (the floor under tables, the
  wall behind bookcases, the far sides of solid things) where no point is kept.

``generate_room`` builds one room in memory; ``contextnet3d.synthetic.writer``
writes rooms in S3DIS's raw layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from contextnet3d.s3dis.room import CLASSES
from contextnet3d.synthetic.geometry import Array, box, cylinder, footprint, place, rectangle, segment_hits_box

#: Mean RGB of the materials every class draws from.
MATERIALS: dict[str, tuple[int, int, int]] = {
    "white": (222, 222, 215),
    "beige": (200, 188, 165),
    "grey": (150, 150, 148),
    "dark": (70, 70, 76),
    "wood": (158, 118, 80),
    "lightwood": (200, 168, 122),
    "blue": (82, 102, 150),
    "green": (92, 128, 100),
    "red": (150, 72, 62),
}
#: Each class's chances over the materials: the overlaps are deliberate.
CLASS_MATERIALS: dict[str, dict[str, float]] = {
    "ceiling": {"white": 0.6, "beige": 0.3, "grey": 0.1},
    "floor": {"grey": 0.35, "beige": 0.2, "wood": 0.25, "dark": 0.2},
    "wall": {"white": 0.5, "beige": 0.3, "grey": 0.2},
    "beam": {"white": 0.5, "beige": 0.3, "grey": 0.2},
    "column": {"white": 0.5, "beige": 0.3, "grey": 0.2},
    "window": {"white": 0.4, "grey": 0.4, "blue": 0.2},
    "door": {"wood": 0.4, "white": 0.3, "grey": 0.2, "dark": 0.1},
    "table": {"wood": 0.35, "lightwood": 0.25, "white": 0.2, "grey": 0.1, "dark": 0.1},
    "chair": {"dark": 0.35, "grey": 0.2, "blue": 0.15, "red": 0.1, "green": 0.1, "wood": 0.1},
    "sofa": {"dark": 0.25, "grey": 0.2, "blue": 0.2, "red": 0.15, "green": 0.15, "beige": 0.05},
    "bookcase": {"wood": 0.35, "lightwood": 0.25, "grey": 0.2, "white": 0.2},
    "board": {"white": 0.7, "green": 0.15, "grey": 0.15},
    "clutter": {name: 1.0 / len(MATERIALS) for name in MATERIALS},
}
#: Room kinds (S3DIS names) and how often each is drawn.
ROOM_KINDS = {"office": 0.5, "conferenceRoom": 0.25, "lounge": 0.25}

#: Scanner noise (metres, per axis).
NOISE = 0.004
#: Below this distance to the nearest scan position every point is kept; beyond
#: it the kept share falls as (distance / it)^-2, down to DENSITY_FLOOR.
FULL_DENSITY_RANGE = 2.0
DENSITY_FLOOR = 0.2
#: Share of occluded points dropped (a few come through gaps and edges).
SHADOW_DROP = 0.95


@dataclass
class Wall:
    """A wall as a frame: ``origin`` on the floor, ``along`` its unit direction,
    ``inward`` the unit normal into the room, ``length`` in metres."""

    origin: Array
    along: Array
    inward: Array
    length: float
    openings: list[tuple[float, float]] = field(default_factory=list)

    def to_world(self, local: Array) -> Array:
        """Local (s along the wall, depth into the room, z) to room coordinates."""
        return (
            self.origin + local[:, :1] * self.along + local[:, 1:2] * self.inward
            + local[:, 2:3] * np.array([0.0, 0.0, 1.0])
        )  # fmt: skip

    def free_span(self, rng: np.random.Generator, width: float, margin: float = 0.25) -> float | None:
        """A start s where [s, s + width] is clear of the wall's openings, or None."""
        for _ in range(30):
            s = rng.uniform(margin, self.length - width - margin) if self.length > width + 2 * margin else None
            if s is None:
                return None
            if all(s + width + 0.15 < a or s > b + 0.15 for a, b in self.openings):
                self.openings.append((s, s + width))
                return s
        return None


class RoomBuilder:
    """Collects the instances of one room and their occluders, then applies the
    scanner (density, shadows, noise) and the colours.

    Args:
        rng: the room's random stream.
        density: points per square metre of building surfaces before the scanner's
            falloff (furniture and small things get more, as they sit closer).
    """

    def __init__(self, rng: np.random.Generator, density: float) -> None:
        self.rng, self.density = rng, density
        self.instances: list[tuple[str, Array, Array]] = []  # (class, points, rgb mean)
        self.occluders: list[tuple[Array, Array]] = []
        self.solids: list[tuple[Array, Array]] = []  # volumes no other point may be inside
        self.taken: list[tuple[Array, Array]] = []  # xy footprints of floor furniture
        self.wall_material = self.material("wall")
        self.ceiling_material = self.material("ceiling")

    def material(self, name: str) -> Array:
        """An instance colour: one of the class's materials, shifted a little."""
        chances = CLASS_MATERIALS[name]
        material = self.rng.choice(list(chances), p=np.array(list(chances.values())))
        return np.asarray(MATERIALS[material], dtype=np.float64) + self.rng.normal(0, 16, 3)

    def add(self, name: str, points: Array, colour: Array | None = None) -> None:
        if len(points):
            self.instances.append((name, points, self.material(name) if colour is None else colour))

    def occlude(self, low: Array, high: Array) -> None:
        self.occluders.append((np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)))

    def solid(self, low: Array, high: Array) -> None:
        self.solids.append((np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)))

    def free_spot(self, half_x: float, half_y: float, yaw: float, size: tuple[float, float], clearance: float) -> Array | None:
        """A centre on the floor where the rotated footprint (grown by ``clearance``)
        overlaps no other floor furniture, or None after a few tries."""
        w, d = size
        for _ in range(120):
            at = np.array([self.rng.uniform(0, w), self.rng.uniform(0, d)])
            low, high = footprint(half_x + clearance, half_y + clearance, yaw, at)
            if low.min() < 0.05 or high[0] > w - 0.05 or high[1] > d - 0.05:
                continue
            if all((high < lo).any() or (low > hi).any() for lo, hi in self.taken):
                self.taken.append(footprint(half_x, half_y, yaw, at))
                return at
        return None

    def finish(self, scanners: Array) -> tuple[Array, Array, Array, Array]:
        """Applies the scanner to every instance: (xyz, rgb uint8, class label, instance id)."""
        rng = self.rng
        xyz = np.concatenate([p for _, p, _ in self.instances])
        owner = np.repeat(np.arange(len(self.instances)), [len(p) for _, p, _ in self.instances])
        keep = np.ones(len(xyz), dtype=bool)
        for low, high in self.solids:
            inner = np.all((xyz > low + 0.01) & (xyz < high - 0.01), axis=1)
            keep &= ~inner
        distance = np.min(np.linalg.norm(xyz[:, None, :] - scanners[None], axis=2), axis=1)
        kept_share = np.clip((FULL_DENSITY_RANGE / np.maximum(distance, 1e-3)) ** 2, DENSITY_FLOOR, 1.0)
        keep &= rng.random(len(xyz)) < kept_share
        xyz, owner = xyz[keep], owner[keep]
        hidden = np.ones(len(xyz), dtype=bool)
        for scanner in scanners:
            from_here = np.zeros(len(xyz), dtype=bool)
            for low, high in self.occluders:
                near = np.all((np.minimum(xyz, scanner) <= high) & (np.maximum(xyz, scanner) >= low), axis=1)
                idx = np.flatnonzero(near & ~from_here)
                if len(idx):
                    from_here[idx] |= segment_hits_box(scanner, xyz[idx], low, high, margin=0.02)
            hidden &= from_here
        keep = ~(hidden & (rng.random(len(xyz)) < SHADOW_DROP))
        xyz, owner = xyz[keep], owner[keep]
        xyz = xyz + rng.normal(0.0, NOISE, xyz.shape)
        means = np.array([c for _, _, c in self.instances])[owner]
        brightness = rng.normal(1.0, 0.07, (len(xyz), 1))
        rgb = np.clip(means * brightness + rng.normal(0, 10, xyz.shape), 0, 255).round().astype(np.uint8)
        label = np.array([CLASSES.index(n) for n, _, _ in self.instances], dtype=np.uint8)[owner]
        return xyz, rgb, label, owner


# -- building elements ---------------------------------------------------------


def _walls(w: float, d: float) -> list[Wall]:
    def wall(origin: tuple[float, float], along: tuple[float, float], inward: tuple[float, float], length: float) -> Wall:
        return Wall(np.array([*origin, 0.0]), np.array([*along, 0.0]), np.array([*inward, 0.0]), length)

    return [
        wall((0, 0), (1, 0), (0, 1), w),
        wall((w, 0), (0, 1), (-1, 0), d),
        wall((w, d), (-1, 0), (0, -1), w),
        wall((0, d), (0, -1), (1, 0), d),
    ]


def _local_box(rng: np.random.Generator, low: tuple[float, ...], high: tuple[float, ...], density: float) -> Array:
    return box(rng, np.array(low), np.array(high), density)


def _door(b: RoomBuilder, wall: Wall, s: float, width: float, height: float) -> list[tuple[float, float, float, float]]:
    rng, rho = b.rng, b.density * 1.5
    recess = -rng.uniform(0.04, 0.07)
    parts = [
        rectangle(rng, (s, recess, 0), (width, 0, 0), (0, 0, height), rho),  # the slab
        rectangle(rng, (s, recess, 0), (0, -recess, 0), (0, 0, height), rho),  # reveals
        rectangle(rng, (s + width, recess, 0), (0, -recess, 0), (0, 0, height), rho),
        rectangle(rng, (s, recess, height), (width, 0, 0), (0, -recess, 0), rho),
    ]
    frame, proud = 0.06, 0.015
    for low, high in (
        ((s - frame, 0, 0), (s, proud, height + frame)),
        ((s + width, 0, 0), (s + width + frame, proud, height + frame)),
        ((s, 0, height), (s + width, proud, height + frame)),
    ):
        parts.append(_local_box(rng, low, high, rho))
    handle_s = s + width - 0.12 if rng.random() < 0.5 else s + 0.05
    parts.append(_local_box(rng, (handle_s, recess, 0.98), (handle_s + 0.07, recess + 0.07, 1.03), rho * 4))
    b.add("door", wall.to_world(np.concatenate(parts)))
    return [(s - frame, s + width + frame, 0.0, height + frame)]


def _window(b: RoomBuilder, wall: Wall, s: float, width: float, sill: float, height: float) -> list[tuple[float, float, float, float]]:
    rng, rho = b.rng, b.density * 1.5
    depth = -rng.uniform(0.10, 0.16)
    top = sill + height
    parts = [
        rectangle(rng, (s, depth, sill), (width, 0, 0), (0, 0, height), rho * 0.3),  # glass: weak returns
        rectangle(rng, (s, depth, sill), (0, -depth, 0), (0, 0, height), rho),
        rectangle(rng, (s + width, depth, sill), (0, -depth, 0), (0, 0, height), rho),
        rectangle(rng, (s, depth, top), (width, 0, 0), (0, -depth, 0), rho),
        rectangle(rng, (s, depth, sill), (width, 0, 0), (0, -depth, 0), rho),
    ]
    if width > 1.2:  # a mullion
        mid = s + width / 2
        parts.append(_local_box(rng, (mid - 0.03, depth, sill), (mid + 0.03, depth + 0.05, top), rho))
    ledge = rng.uniform(0.04, 0.15)
    parts.append(_local_box(rng, (s - 0.05, 0, sill - 0.03), (s + width + 0.05, ledge, sill), rho))
    b.add("window", wall.to_world(np.concatenate(parts)), b.material("window"))
    return [(s, s + width, sill, top)]


def _board(b: RoomBuilder, wall: Wall, s: float, width: float, bottom: float, height: float) -> list[tuple[float, float, float, float]]:
    rng, rho = b.rng, b.density * 1.5
    proud = rng.uniform(0.012, 0.03)
    parts = [_local_box(rng, (s, 0, bottom), (s + width, proud, bottom + height), rho)]
    if rng.random() < 0.7:  # a pen tray
        parts.append(_local_box(rng, (s + 0.1, 0, bottom - 0.04), (s + width - 0.1, 0.07, bottom), rho * 2))
    b.add("board", wall.to_world(np.concatenate(parts)))
    return [(s, s + width, bottom, bottom + height)]


def _wall_surface(b: RoomBuilder, wall: Wall, h: float, holes: list[tuple[float, float, float, float]]) -> None:
    local = rectangle(b.rng, (0, 0, 0), (wall.length, 0, 0), (0, 0, h), b.density)
    keep = np.ones(len(local), dtype=bool)
    for s0, s1, z0, z1 in holes:
        keep &= ~((local[:, 0] > s0) & (local[:, 0] < s1) & (local[:, 2] > z0) & (local[:, 2] < z1))
    b.add("wall", wall.to_world(local[keep]), b.wall_material)


def _wall_clutter(b: RoomBuilder, wall: Wall, h: float) -> None:
    """Pictures (thin panels like boards, smaller) and radiators (low, deeper)."""
    rng, rho = b.rng, b.density * 2
    for _ in range(rng.integers(0, 3)):
        width = rng.uniform(0.3, 1.0)
        s = wall.free_span(rng, width)
        if s is None:
            continue
        if rng.random() < 0.6:
            bottom, height, depth = rng.uniform(1.2, 1.6), rng.uniform(0.3, 0.8), rng.uniform(0.01, 0.04)
        else:
            bottom, height, depth = rng.uniform(0.1, 0.25), rng.uniform(0.4, 0.6), rng.uniform(0.06, 0.12)
        b.add("clutter", wall.to_world(_local_box(rng, (s, 0, bottom), (s + width, depth, bottom + height), rho)))


def _beams(b: RoomBuilder, w: float, d: float, h: float) -> None:
    rng = b.rng
    for _ in range(rng.integers(1, 3)):
        width, depth = rng.uniform(0.25, 0.45), rng.uniform(0.3, 0.5)
        if rng.random() < 0.5:
            x = rng.uniform(0.8, w - 0.8)
            low, high = np.array([x - width / 2, 0.0, h - depth]), np.array([x + width / 2, d, h])
        else:
            y = rng.uniform(0.8, d - 0.8)
            low, high = np.array([0.0, y - width / 2, h - depth]), np.array([w, y + width / 2, h])
        points = box(rng, low, high, b.density * 1.3)
        points = points[points[:, 2] < h - 1e-6]  # the top face is in the ceiling
        b.add("beam", points, b.ceiling_material + rng.normal(0, 8, 3))
        b.occlude(low, high)
        b.solid(low, high)


def _columns(b: RoomBuilder, walls: list[Wall], h: float) -> None:
    rng = b.rng
    for _ in range(rng.integers(1, 3)):
        wall = walls[rng.integers(4)]
        side = rng.uniform(0.3, 0.6)
        s = wall.free_span(rng, side, margin=0.0 if rng.random() < 0.3 else 0.4)
        if s is None:
            continue
        proud = rng.uniform(0.15, side)
        local = _local_box(rng, (s, -0.2, 0), (s + side, proud, h), b.density * 1.3)
        local = local[(local[:, 1] > -1e-6) & (local[:, 2] < h - 1e-6) & (local[:, 2] > 1e-6)]
        points = wall.to_world(local)
        corners = wall.to_world(np.array([[s, 0.0, 0.0], [s + side, proud, h]]))
        low, high = corners.min(axis=0), corners.max(axis=0)
        b.add("column", points, b.wall_material + rng.normal(0, 8, 3))
        b.occlude(low, high)
        b.solid(low, high)
        # Nothing stands where the column is.
        b.taken.append((low[:2] - 0.05, high[:2] + 0.05))


# -- furniture -------------------------------------------------------------------


def _table(b: RoomBuilder, size: tuple[float, float], length: float, depth: float, yaw: float) -> tuple[Array, float] | None:
    rng, rho = b.rng, b.density * 2.0
    at = b.free_spot(length / 2, depth / 2, yaw, size, clearance=0.55)
    if at is None:
        return None
    height, thick = rng.uniform(0.70, 0.78), rng.uniform(0.025, 0.05)
    hx, hy = length / 2, depth / 2
    parts = [box(rng, (-hx, -hy, height - thick), (hx, hy, height), rho)]
    if rng.random() < 0.6:
        leg = rng.uniform(0.04, 0.07)
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx, cy = sx * (hx - 0.06), sy * (hy - 0.06)
                parts.append(box(rng, (cx - leg / 2, cy - leg / 2, 0), (cx + leg / 2, cy + leg / 2, height - thick), rho, bottom=False))
    else:  # panel legs at the ends
        for sx in (-1, 1):
            cx = sx * (hx - 0.05)
            parts.append(box(rng, (cx - 0.02, -hy + 0.05, 0), (cx + 0.02, hy - 0.05, height - thick), rho, bottom=False))
    centre = np.array([at[0], at[1], 0.0])
    b.add("table", place(np.concatenate(parts), yaw, centre))
    low, high = footprint(hx, hy, yaw, at)
    b.occlude(np.array([*low, height - thick]), np.array([*high, height]))
    _things_on(b, centre, hx, hy, yaw, height)
    return centre, height


def _things_on(b: RoomBuilder, centre: Array, hx: float, hy: float, yaw: float, height: float) -> None:
    """Clutter on a surface: monitors, boxes, cups and bottles."""
    rng, rho = b.rng, b.density * 2.5
    for _ in range(rng.integers(1, 5)):
        x, y = rng.uniform(-hx + 0.15, hx - 0.15), rng.uniform(-hy + 0.1, hy - 0.1)
        kind = rng.random()
        if kind < 0.3:  # a monitor: a thin upright panel on a foot
            w, t, tall = rng.uniform(0.4, 0.6), rng.uniform(0.02, 0.06), rng.uniform(0.3, 0.4)
            local = np.concatenate([
                box(rng, (x - w / 2, y - t / 2, 0.1), (x + w / 2, y + t / 2, 0.1 + tall), rho),
                box(rng, (x - 0.1, y - 0.1, 0), (x + 0.1, y + 0.1, 0.1), rho, bottom=False),
            ])  # fmt: skip
        elif kind < 0.7:
            sx, sy, sz = rng.uniform(0.08, 0.4, 2).tolist() + [rng.uniform(0.03, 0.3)]
            local = box(rng, (x - sx / 2, y - sy / 2, 0), (x + sx / 2, y + sy / 2, sz), rho, bottom=False)
        else:
            local = cylinder(rng, (x, y, 0), rng.uniform(0.03, 0.08), rng.uniform(0.08, 0.3), rho)
        local = place(local, rng.uniform(-0.4, 0.4), (0, 0, 0))
        b.add("clutter", place(local, yaw, centre + np.array([0, 0, height])))


def _chair(b: RoomBuilder, at: Array, yaw: float) -> None:
    rng, rho = b.rng, b.density * 2.2
    w = rng.uniform(0.42, 0.52)
    seat_z, thick = rng.uniform(0.42, 0.5), rng.uniform(0.04, 0.08)
    back_top = rng.uniform(0.8, 1.0)
    hw = w / 2
    # Local frame: the sitter faces +x; the back is at -x.
    parts = [
        box(rng, (-hw, -hw, seat_z - thick), (hw, hw, seat_z), rho),
        box(rng, (-hw - 0.05, -hw, seat_z), (-hw, hw, back_top), rho),
    ]
    if rng.random() < 0.5:  # four legs
        for sx in (-1, 1):
            for sy in (-1, 1):
                c = np.array([sx * (hw - 0.03), sy * (hw - 0.03)])
                parts.append(box(rng, (c[0] - 0.015, c[1] - 0.015, 0), (c[0] + 0.015, c[1] + 0.015, seat_z - thick), rho, bottom=False))
    else:  # an office chair: a pole on a five-armed star
        parts.append(cylinder(rng, (0, 0, 0.08), 0.025, seat_z - thick - 0.08, rho))
        for k in range(5):
            arm = box(rng, (0, -0.02, 0.04), (0.3, 0.02, 0.08), rho)
            parts.append(place(arm, k * 2 * np.pi / 5, (0, 0, 0)))
        if rng.random() < 0.5:  # arm rests
            for sy in (-1, 1):
                parts.append(box(rng, (-hw, sy * hw - 0.03, seat_z + 0.18), (hw - 0.1, sy * hw + 0.03, seat_z + 0.22), rho))
    centre = np.array([at[0], at[1], 0.0])
    b.add("chair", place(np.concatenate(parts), yaw, centre))
    for low, high in (((-hw, -hw, seat_z - thick), (hw, hw, seat_z)), ((-hw - 0.05, -hw, seat_z), (-hw, hw, back_top))):
        corners = place(np.array([low, high, [low[0], high[1], 0], [high[0], low[1], 0]], dtype=np.float64), yaw, centre)
        b.occlude(np.array([*corners[:, :2].min(axis=0), low[2]]), np.array([*corners[:, :2].max(axis=0), high[2]]))


def _chairs_around(b: RoomBuilder, centre: Array, length: float, depth: float, yaw: float, count: int) -> None:
    rng = b.rng
    spots = []
    for side in (-1, 1):
        n = max(1, int(length // 0.7))
        for k in range(n):
            x = -length / 2 + (k + 0.5) * length / n
            spots.append((np.array([x, side * (depth / 2 + rng.uniform(0.2, 0.4))]), -side * np.pi / 2))
    if length > 1.6:
        for side in (-1, 1):
            spots.append((np.array([side * (length / 2 + rng.uniform(0.2, 0.4)), 0.0]), np.pi if side > 0 else 0.0))
    for i in rng.permutation(len(spots))[:count]:
        offset, facing = spots[i]
        c, s = np.cos(yaw), np.sin(yaw)
        at = centre[:2] + np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
        _chair(b, at, yaw + facing + rng.uniform(-0.35, 0.35))


def _sofa(b: RoomBuilder, size: tuple[float, float]) -> None:
    rng, rho = b.rng, b.density * 2.0
    length, depth = rng.uniform(1.4, 2.3), rng.uniform(0.8, 0.95)
    yaw = rng.choice([0.0, np.pi / 2, np.pi, 3 * np.pi / 2]) + rng.uniform(-0.15, 0.15)
    at = b.free_spot(length / 2, depth / 2, yaw, size, clearance=0.3)
    if at is None:
        return
    hx, hy = length / 2, depth / 2
    seat, back, arm = rng.uniform(0.38, 0.46), rng.uniform(0.75, 0.9), rng.uniform(0.12, 0.22)
    arm_top = rng.uniform(0.55, 0.68)
    pieces = [
        ((-hx + arm, -hy, 0.08), (hx - arm, hy - 0.22, seat)),  # seat cushions
        ((-hx, hy - 0.22, 0.08), (hx, hy, back)),  # back
        ((-hx, -hy, 0.08), (-hx + arm, hy - 0.22, arm_top)),  # arms
        ((hx - arm, -hy, 0.08), (hx, hy - 0.22, arm_top)),
    ]
    parts = [box(rng, low, high, rho, bottom=False) for low, high in pieces]
    for sx in (-1, 1):  # short feet
        for sy in (-1, 1):
            parts.append(box(rng, (sx * (hx - 0.06) - 0.02, sy * (hy - 0.06) - 0.02, 0), (sx * (hx - 0.06) + 0.02, sy * (hy - 0.06) + 0.02, 0.08), rho, bottom=False))
    centre = np.array([at[0], at[1], 0.0])
    b.add("sofa", place(np.concatenate(parts), yaw, centre))
    low, high = footprint(hx, hy, yaw, at)
    b.occlude(np.array([*low, 0.08]), np.array([*high, seat]))


def _bookcase(b: RoomBuilder, wall: Wall) -> bool:
    rng, rho = b.rng, b.density * 1.0
    width, depth, height = rng.uniform(0.8, 1.6), rng.uniform(0.3, 0.42), rng.uniform(1.6, 2.2)
    s = wall.free_span(rng, width, margin=0.1)
    if s is None:
        return False
    board = 0.02
    parts = [
        _local_box(rng, (s, 0, 0), (s + board, depth, height), rho),
        _local_box(rng, (s + width - board, 0, 0), (s + width, depth, height), rho),
        _local_box(rng, (s, 0, height - board), (s + width, depth, height), rho),
        rectangle(rng, (s, 0.01, 0), (width, 0, 0), (0, 0, height), rho),  # back
    ]
    books = []
    levels = np.arange(0.05, height - 0.25, rng.uniform(0.32, 0.4))
    for z in levels:
        parts.append(_local_box(rng, (s, 0, z), (s + width, depth, z + board), rho))
        x = s + board
        while x < s + width - board - 0.05:  # a row of books with gaps
            w = rng.uniform(0.02, 0.06)
            if rng.random() < 0.75:
                tall, deep = rng.uniform(0.15, 0.28), rng.uniform(0.15, depth - 0.03)
                books.append(_local_box(rng, (x, depth - deep, z + board), (x + w, depth - 0.01, z + board + tall), rho * 0.6))
            x += w + rng.uniform(0.0, 0.04)
    colour = b.material("bookcase")
    b.add("bookcase", wall.to_world(np.concatenate(parts)), colour)
    if books:
        b.add("bookcase", wall.to_world(np.concatenate(books)), colour + rng.normal(0, 30, 3))
    corners = wall.to_world(np.array([[s, 0.0, 0.0], [s + width, depth, height]]))
    low, high = corners.min(axis=0), corners.max(axis=0)
    b.taken.append((low[:2] - 0.05, high[:2] + 0.05))
    back = wall.to_world(np.array([[s, 0.0, 0.0], [s + width, 0.02, height]]))
    b.occlude(back.min(axis=0), back.max(axis=0))
    return True


def _floor_clutter(b: RoomBuilder, size: tuple[float, float], count: int) -> None:
    rng, rho = b.rng, b.density * 2.2
    for _ in range(count):
        yaw = rng.uniform(0, 2 * np.pi)
        if rng.random() < 0.4:
            r, tall = rng.uniform(0.1, 0.25), rng.uniform(0.2, 0.7)
            at = b.free_spot(r, r, 0.0, size, clearance=0.05)
            if at is not None:
                b.add("clutter", cylinder(rng, (at[0], at[1], 0), r, tall, rho))
        else:
            sx, sy, sz = rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.7), rng.uniform(0.1, 1.2)
            at = b.free_spot(sx / 2, sy / 2, yaw, size, clearance=0.05)
            if at is not None:
                local = box(rng, (-sx / 2, -sy / 2, 0), (sx / 2, sy / 2, sz), rho, bottom=False)
                b.add("clutter", place(local, yaw, (at[0], at[1], 0)))
                low, high = footprint(sx / 2, sy / 2, yaw, at)
                b.occlude(np.array([*low, 0.0]), np.array([*high, sz]))


def _ceiling_lamps(b: RoomBuilder, w: float, d: float, h: float) -> None:
    rng = b.rng
    for _ in range(rng.integers(1, 4)):
        sx, sy = rng.uniform(0.3, 1.2), rng.uniform(0.2, 0.6)
        x, y = rng.uniform(sx, w - sx), rng.uniform(sy, d - sy)
        drop = rng.uniform(0.03, 0.08)
        points = box(rng, (x - sx / 2, y - sy / 2, h - drop), (x + sx / 2, y + sy / 2, h), b.density * 2)
        b.add("clutter", points[points[:, 2] < h - 1e-6])


# -- the room ----------------------------------------------------------------------


def generate_room(rng: np.random.Generator, kind: str, *, density: float = 600.0) -> dict[str, np.ndarray]:
    """One room of the given kind, shifted so its minimum corner is near the origin.

    Args:
        rng: the room's random stream (the room is a function of it).
        kind: one of :data:`ROOM_KINDS` (``office``, ``conferenceRoom``, ``lounge``).
        density: building-surface points per square metre before the scanner's
            falloff; a room holds about 100 x density points.

    Returns:
        ``xyz`` float64 (N, 3) metres, ``rgb`` uint8 (N, 3), ``label`` uint8 (N,)
        (indices into ``CLASSES``), ``instance`` int64 (N,): the annotation file
        each point belongs to, numbered in the order of ``instance_class``.
    """
    if kind not in ROOM_KINDS:
        raise ValueError(f"room kind must be one of {list(ROOM_KINDS)}, got {kind!r}")
    w, d, h = rng.uniform(4.5, 8.0), rng.uniform(3.5, 6.5), rng.uniform(2.7, 3.3)
    size = (w, d)
    b = RoomBuilder(rng, density)
    walls = _walls(w, d)
    b.add("floor", rectangle(rng, (0, 0, 0), (w, 0, 0), (0, d, 0), density))
    b.add("ceiling", rectangle(rng, (0, 0, h), (w, 0, 0), (0, d, 0), density), b.ceiling_material)
    _columns(b, walls, h)
    holes: dict[int, list[tuple[float, float, float, float]]] = {k: [] for k in range(4)}

    def on_a_wall(make, width: float, *args: float, tries: int = 8) -> None:
        for _ in range(tries):
            k = int(rng.integers(4))
            s = walls[k].free_span(rng, width + 0.15)
            if s is not None:
                holes[k] += make(b, walls[k], s + 0.07, width, *args)
                return

    for _ in range(rng.integers(1, 3)):
        on_a_wall(_door, rng.uniform(0.85, 1.0) * (2 if rng.random() < 0.15 else 1), rng.uniform(2.0, 2.2))
    for _ in range(rng.integers(1, 4)):
        on_a_wall(_window, rng.uniform(0.8, 2.2), rng.uniform(0.8, 1.0), rng.uniform(1.0, 1.5))
    for _ in range(rng.integers(1, 3) if kind != "lounge" else 1):
        on_a_wall(_board, rng.uniform(1.2, 2.6), rng.uniform(0.8, 1.0), rng.uniform(0.9, 1.3))
    for k, wall in enumerate(walls):
        _wall_surface(b, wall, h, holes[k])
    for _ in range(rng.integers(1, 3) if kind == "office" else 1):
        for k in rng.permutation(4):  # the first wall with room for it
            if _bookcase(b, walls[k]):
                break
    for wall in walls:
        _wall_clutter(b, wall, h)
    _beams(b, w, d, h)
    _ceiling_lamps(b, w, d, h)

    if kind == "conferenceRoom":
        tables = [(rng.uniform(2.0, min(3.6, w - 2.0)), rng.uniform(1.0, 1.4), rng.integers(5, 11))]
    elif kind == "office":
        tables = [(rng.uniform(1.2, 1.8), rng.uniform(0.6, 0.9), rng.integers(1, 3)) for _ in range(rng.integers(2, 5))]
    else:
        tables = [(rng.uniform(0.8, 1.2), rng.uniform(0.5, 0.8), 0) for _ in range(rng.integers(1, 3))]
    if kind != "conferenceRoom":  # the big table needs its room first
        for _ in range(rng.integers(1, 3) if kind == "lounge" else 1):
            _sofa(b, size)
    placed_any = False
    for length, depth, chairs in tables:
        for shrink in (1.0, 0.8, 0.6):  # a smaller table where the first does not fit
            yaw = rng.choice([0.0, np.pi / 2]) + (rng.uniform(-0.2, 0.2) if rng.random() < 0.5 else 0.0)
            placed = _table(b, size, length * shrink, depth, yaw)
            if placed is not None:
                placed_any = True
                if chairs:
                    _chairs_around(b, placed[0], length * shrink, depth, yaw, int(chairs))
                break
            if placed_any:
                break
    if kind == "conferenceRoom":
        _sofa(b, size)
    for _ in range(rng.integers(1, 4)):  # free chairs
        yaw = rng.uniform(0, 2 * np.pi)
        at = b.free_spot(0.3, 0.3, yaw, size, clearance=0.1)
        if at is not None:
            _chair(b, at, yaw)
    _floor_clutter(b, size, int(rng.integers(2, 7)))

    scanners = np.column_stack([rng.uniform(0.25, 0.75, 2) * w, rng.uniform(0.25, 0.75, 2) * d, rng.uniform(1.3, 1.8, 2)])
    xyz, rgb, label, owner = b.finish(scanners)
    return {
        "xyz": xyz,
        "rgb": rgb,
        "label": label,
        "instance": owner,
        "instance_class": np.array([CLASSES.index(n) for n, _, _ in b.instances], dtype=np.uint8),
    }
