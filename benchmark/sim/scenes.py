"""Procedural apartments: rooms with doorways, a furniture catalogue of many heights, MJCF text.

Every piece of geometry is a box or a cylinder (``FurnitureItem``), so plans, MJCF and
exports share one description. Heights span the body on purpose (docs/spec.md §8): low pieces
hit feet and legs, mid pieces hands and torso, overhead pieces the head.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from benchmark.sim.record import FurnitureItem, ScenePlan

CEILING_M = 2.6
WALL_HALF_THICKNESS = 0.05
DOOR_WIDTH = (0.9, 1.2)
FLOOR_RESOLUTION = 0.1
#: Parts whose bottom is below this block the floor map (beams and lamps above do not).
BLOCKS_FLOOR_BELOW_M = 1.2
#: Kinds drawn as cylinders (half_size = (r, r, half height)); everything else is a box.
CYLINDERS = frozenset({"pole", "plant", "floor_lamp", "hanging_lamp", "stool"})

Part = tuple[str, tuple[float, float, float], tuple[float, float, float]]  # kind, centre offset, half size


def _box(kind: str, w: float, d: float, h: float, z0: float = 0.0) -> Part:
    return kind, (0.0, 0.0, z0 + h / 2), (w / 2, d / 2, h / 2)


def _legged(kind: str, w: float, d: float, h: float, top: float = 0.04, leg: float = 0.05) -> list[Part]:
    """A slab on four legs: the legs catch feet and shins, the top hands and hips."""
    parts = [(kind, (0.0, 0.0, h - top / 2), (w / 2, d / 2, top / 2))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append((kind, (sx * (w / 2 - leg), sy * (d / 2 - leg), (h - top) / 2),
                          (leg / 2, leg / 2, (h - top) / 2)))
    return parts


def _chair(rng: np.random.Generator) -> list[Part]:
    w = rng.uniform(0.4, 0.5)
    seat = rng.uniform(0.42, 0.48)
    return _legged("chair", w, w, seat) + [("chair", (-w / 2 + 0.03, 0.0, seat + 0.22), (0.03, w / 2, 0.22))]


def _sofa(rng: np.random.Generator) -> list[Part]:
    w, d = rng.uniform(1.6, 2.2), rng.uniform(0.8, 0.95)
    return [_box("sofa", w, d, 0.45), ("sofa", (0.0, -d / 2 + 0.1, 0.65), (w / 2, 0.1, 0.2))]


def _floor_lamp(rng: np.random.Generator) -> list[Part]:
    h = rng.uniform(1.4, 1.8)
    return [("floor_lamp", (0.0, 0.0, h / 2), (0.025, 0.025, h / 2)),
            ("floor_lamp", (0.0, 0.0, h + 0.12), (0.2, 0.2, 0.12))]


def _plant(rng: np.random.Generator) -> list[Part]:
    pot = rng.uniform(0.3, 0.5)
    r = rng.uniform(0.15, 0.25)
    return [("plant", (0.0, 0.0, pot / 2), (r, r, pot / 2)),
            ("plant", (0.0, 0.0, pot + 0.4), (r * 1.5, r * 1.5, 0.4))]


def _hanging_lamp(rng: np.random.Generator) -> list[Part]:
    bottom = rng.uniform(1.4, 1.9)
    r = rng.uniform(0.15, 0.3)
    return [("hanging_lamp", (0.0, 0.0, bottom + 0.1), (r, r, 0.1)),
            ("hanging_lamp", (0.0, 0.0, (bottom + 0.2 + CEILING_M) / 2), (0.01, 0.01, (CEILING_M - bottom - 0.2) / 2))]


def _wall_shelf(rng: np.random.Generator) -> list[Part]:
    return [_box("wall_shelf", rng.uniform(0.8, 1.6), rng.uniform(0.25, 0.4), 0.04, rng.uniform(1.4, 1.9))]


@dataclass(frozen=True)
class Kind:
    """One catalogue entry: its height category and how to draw a random instance."""

    category: str                                   # low | mid | tall | overhead | slender
    make: Callable[[np.random.Generator], list[Part]]
    against_wall: bool = False


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


CATALOGUE: dict[str, Kind] = {
    "coffee_table": Kind("low", lambda r: _legged("coffee_table", _u(r, .8, 1.2), _u(r, .5, .7), _u(r, .38, .48))),
    "stool": Kind("low", lambda r: [("stool", (0, 0, .25), (_u(r, .16, .22),) * 2 + (.25,))]),
    "box": Kind("low", lambda r: [_box("box", _u(r, .3, .7), _u(r, .3, .6), _u(r, .15, .45))]),
    "crate": Kind("low", lambda r: [_box("crate", _u(r, .3, .5), _u(r, .25, .4), _u(r, .14, .3))]),
    "shoe_rack": Kind("low", lambda r: [_box("shoe_rack", _u(r, .6, 1.1), _u(r, .28, .38), _u(r, .2, .35))],
                      against_wall=True),
    "bed": Kind("low", lambda r: [_box("bed", _u(r, 1.4, 1.8), _u(r, 1.9, 2.1), _u(r, .45, .6))], against_wall=True),
    "table": Kind("mid", lambda r: _legged("table", _u(r, 1.2, 1.8), _u(r, .8, 1.0), _u(r, .72, .78))),
    "desk": Kind("mid", lambda r: _legged("desk", _u(r, 1.0, 1.5), _u(r, .6, .75), _u(r, .72, .78)), against_wall=True),
    "counter": Kind("mid", lambda r: [_box("counter", _u(r, 1.2, 2.4), _u(r, .6, .7), _u(r, .88, .95))],
                    against_wall=True),
    "chair": Kind("mid", _chair),
    "sofa": Kind("mid", _sofa, against_wall=True),
    "shelf": Kind("tall", lambda r: [_box("shelf", _u(r, .8, 1.2), _u(r, .3, .45), _u(r, 1.7, 2.1))],
                  against_wall=True),
    "wardrobe": Kind("tall", lambda r: [_box("wardrobe", _u(r, 1.0, 1.6), _u(r, .55, .65), _u(r, 1.9, 2.2))],
                     against_wall=True),
    "fridge": Kind("tall", lambda r: [_box("fridge", _u(r, .6, .8), _u(r, .6, .7), _u(r, 1.7, 1.9))],
                   against_wall=True),
    "hanging_lamp": Kind("overhead", _hanging_lamp),
    "wall_shelf": Kind("overhead", _wall_shelf, against_wall=True),
    "beam": Kind("overhead", lambda r: [_box("beam", 0.0, _u(r, .15, .3), _u(r, .15, .3), _u(r, 1.45, 1.9))]),
    "pole": Kind("slender", lambda r: [("pole", (0, 0, CEILING_M / 2), (_u(r, .03, .06),) * 2 + (CEILING_M / 2,))]),
    "plant": Kind("slender", _plant),
    "floor_lamp": Kind("slender", _floor_lamp),
}


def _room_grid(rng: np.random.Generator, n: int) -> tuple[list[np.ndarray], list[tuple[int, float, float, float]]]:
    """Rooms as a split rectangle, and the interior wall segments (axis, coord, from, to) between them."""
    cols, rows = {1: (1, 1), 2: (2, 1), 3: (2, 2), 4: (2, 2)}[n]
    side = {1: (5.5, 7.5), 2: (4.5, 6.5), 3: (4.0, 5.5), 4: (3.8, 5.2)}[n]   # fewer rooms, bigger rooms
    xs = np.cumsum([0.0] + [rng.uniform(*side) for _ in range(cols)])
    ys = np.cumsum([0.0] + [rng.uniform(*side) for _ in range(rows)])
    if n == 1:
        return [np.array([0, 0, xs[1], ys[1]])], []
    if n == 2:
        return ([np.array([0, 0, xs[1], ys[1]]), np.array([xs[1], 0, xs[2], ys[1]])],
                [(0, xs[1], 0.0, ys[1])])
    rooms = [np.array([xs[1], 0, xs[2], ys[1]]), np.array([xs[1], ys[1], xs[2], ys[2]])]
    segments = [(0, xs[1], 0.0, ys[1]), (0, xs[1], ys[1], ys[2]), (1, ys[1], xs[1], xs[2])]
    if n == 3:
        rooms.insert(0, np.array([0, 0, xs[1], ys[2]]))
    else:
        rooms[:0] = [np.array([0, 0, xs[1], ys[1]]), np.array([0, ys[1], xs[1], ys[2]])]
        segments.append((1, ys[1], 0.0, xs[1]))
    return rooms, segments


def _wall(axis: int, coord: float, a: float, b: float) -> FurnitureItem:
    """A wall along y (axis 0, at x = coord) or along x (axis 1, at y = coord) from a to b."""
    mid, half = (a + b) / 2, (b - a) / 2 + WALL_HALF_THICKNESS
    center = np.array([coord, mid, CEILING_M / 2] if axis == 0 else [mid, coord, CEILING_M / 2])
    half_size = np.array([WALL_HALF_THICKNESS, half, CEILING_M / 2] if axis == 0
                         else [half, WALL_HALF_THICKNESS, CEILING_M / 2])
    return FurnitureItem(kind="wall", center=center, half_size=half_size, yaw=0.0,
                         rgba=np.array([0.85, 0.82, 0.75, 1.0]))


def _walls(rng: np.random.Generator, rooms: list[np.ndarray], segments) -> list[FurnitureItem]:
    x1 = max(r[2] for r in rooms)
    y1 = max(r[3] for r in rooms)
    walls = [_wall(0, 0.0, 0.0, y1), _wall(0, x1, 0.0, y1), _wall(1, 0.0, 0.0, x1), _wall(1, y1, 0.0, x1)]
    for axis, coord, a, b in segments:
        width = rng.uniform(*DOOR_WIDTH)
        door = rng.uniform(a + 0.3, b - 0.3 - width)
        walls += [_wall(axis, coord, a, door), _wall(axis, coord, door + width, b)]
    for w in walls:
        w.rgba = np.array([*rng.uniform(0.55, 0.95, 3), 1.0])
    return walls


def footprint(item: FurnitureItem) -> np.ndarray:
    """(xmin, ymin, xmax, ymax) of an item, yaw being a multiple of 90 degrees."""
    hx, hy = item.half_size[:2]
    if abs(np.sin(item.yaw)) > 0.5:
        hx, hy = hy, hx
    return np.array([item.center[0] - hx, item.center[1] - hy, item.center[0] + hx, item.center[1] + hy])


def _place(rng: np.random.Generator, kind: str, room: np.ndarray,
           taken: list[np.ndarray]) -> list[FurnitureItem] | None:
    """One instance of ``kind`` in ``room`` not overlapping ``taken`` footprints, or None."""
    entry = CATALOGUE[kind]
    parts = entry.make(rng)
    rgba = np.array([*rng.uniform(0.1, 1.0, 3), 1.0])
    if kind == "beam":                  # spans the room wall to wall at head height
        axis = int(rng.integers(2))
        length = room[2 + axis] - room[axis]
        pos = rng.uniform(room[1 - axis] + 0.6, room[3 - axis] - 0.6)
        _, (_, _, cz), (_, hy, hz) = parts[0]
        center = np.array([room[0] + length / 2, pos, cz] if axis == 0 else [pos, room[1] + length / 2, cz])
        half = np.array([length / 2, hy, hz] if axis == 0 else [hy, length / 2, hz])
        return [FurnitureItem(kind=kind, center=center, half_size=half, yaw=0.0, rgba=rgba)]
    ext = np.max([np.abs(off[:2]) + half[:2] for _, off, half in parts], axis=0)
    yaw = float(rng.integers(4)) * np.pi / 2
    if entry.against_wall:
        side = int(rng.integers(4))           # 0: xmin, 1: ymin, 2: xmax, 3: ymax wall
        yaw = (side - 1) * np.pi / 2           # turns the item's local -y towards that wall
    if abs(np.sin(yaw)) > 0.5:
        ext = ext[::-1]
    lo = room[:2] + ext + WALL_HALF_THICKNESS + 0.02
    hi = room[2:] - ext - WALL_HALF_THICKNESS - 0.02
    if np.any(lo >= hi):
        return None
    xy = rng.uniform(lo, hi)
    if entry.against_wall:
        xy[side % 2] = lo[side % 2] if side < 2 else hi[side % 2]
    rect = np.array([*(xy - ext), *(xy + ext)])
    if entry.category != "overhead" and any(_overlap(rect, t) for t in taken):
        return None
    if entry.category != "overhead":
        taken.append(rect)
    c, s = np.cos(yaw), np.sin(yaw)
    items = []
    for part_kind, off, half in parts:
        ox, oy = c * off[0] - s * off[1], s * off[0] + c * off[1]
        items.append(FurnitureItem(kind=part_kind, center=np.array([xy[0] + ox, xy[1] + oy, off[2]]),
                                   half_size=np.array(half, dtype=float), yaw=yaw, rgba=rgba))
    return items


def _overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.1) -> bool:
    return bool(a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap)


def bounds(rooms: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """World xy of the apartment's lower-left and upper-right corners."""
    r = np.array(rooms)
    return r[:, :2].min(axis=0), r[:, 2:].max(axis=0)


def floor_map(rooms: list[np.ndarray], items: list[FurnitureItem]) -> tuple[np.ndarray, np.ndarray]:
    """Traversable-floor mask (row = y, column = x) and the world xy of cell [0, 0]."""
    lo, hi = bounds(rooms)
    origin = lo
    shape = (int(np.ceil((hi[1] - lo[1]) / FLOOR_RESOLUTION)), int(np.ceil((hi[0] - lo[0]) / FLOOR_RESOLUTION)))
    ys = (np.arange(shape[0]) + 0.5) * FLOOR_RESOLUTION + lo[1]
    xs = (np.arange(shape[1]) + 0.5) * FLOOR_RESOLUTION + lo[0]
    mask = np.zeros(shape, bool)
    for r in rooms:
        mask[np.ix_((ys > r[1]) & (ys < r[3]), (xs > r[0]) & (xs < r[2]))] = True
    for it in items:
        if it.center[2] - it.half_size[2] >= BLOCKS_FLOOR_BELOW_M:
            continue
        fp = footprint(it) + np.array([-1, -1, 1, 1]) * FLOOR_RESOLUTION / 2   # every cell it touches
        mask[np.ix_((ys > fp[1]) & (ys < fp[3]), (xs > fp[0]) & (xs < fp[2]))] = False
    return mask, origin


def make_plan(scene_id: str, rooms: list[np.ndarray], items: list[FurnitureItem]) -> ScenePlan:
    """A plan from given rooms and items (hand-placed test scenes use this directly)."""
    mask, origin = floor_map(rooms, items)
    return ScenePlan(scene_id=scene_id, rooms=rooms, items=items, floor_mask=mask,
                     floor_origin=origin, floor_resolution=FLOOR_RESOLUTION)


def hand_placed_plan(scene_id: str, room: tuple[float, float, float, float], items: list[FurnitureItem], *,
                     walls: bool = True) -> ScenePlan:
    """One room (xmin, ymin, xmax, ymax) with the given items, closed by four walls unless ``walls=False``."""
    rect = np.array(room, float)
    x0, y0, x1, y1 = rect
    enclosure = ([_wall(0, x0, y0, y1), _wall(0, x1, y0, y1), _wall(1, y0, x0, x1), _wall(1, y1, x0, x1)]
                 if walls else [])
    return make_plan(scene_id, [rect], enclosure + list(items))


def random_plan(rng: np.random.Generator, scene_id: str, rooms: tuple[int, int],
                furniture: tuple[int, int]) -> ScenePlan:
    """A procedural apartment: 1-4 rooms with doorways, then furniture until the count is reached."""
    n_rooms = int(rng.integers(rooms[0], rooms[1] + 1))
    room_rects, segments = _room_grid(rng, n_rooms)
    items = _walls(rng, room_rects, segments)
    target = int(rng.integers(furniture[0], furniture[1] + 1))
    kinds = sorted(CATALOGUE)
    taken: list[np.ndarray] = []
    placed = tries = overhead = 0
    # Every kind once first (so small scenes still span heights), then random kinds. Overhead
    # pieces always fit, so they are capped to keep the floor furnished and some head room.
    order = list(rng.permutation(kinds))
    while placed < target and tries < 20 * target:
        kind = order[placed] if placed < len(order) else kinds[int(rng.integers(len(kinds)))]
        tries += 1
        is_overhead = CATALOGUE[kind].category == "overhead"
        if is_overhead and overhead >= 1 + n_rooms:
            if placed < len(order):
                order.pop(placed)
            continue
        new = _place(rng, kind, room_rects[int(rng.integers(n_rooms))], taken)
        if new is None:
            if tries % 5 == 0 and placed < len(order):
                order.append(order.pop(placed))
            continue
        items += new
        placed += 1
        overhead += is_overhead
    return make_plan(scene_id, room_rects, items)


def pieces_of(plan: ScenePlan) -> int:
    """Number of furniture pieces (multi-part pieces count once): items sharing a colour and kind."""
    return len({(it.kind, tuple(it.rgba)) for it in plan.items if it.kind != "wall"})


# ----------------------------------------------------------------------------- MJCF

_TEXTURES = ("checker", "gradient", "flat")
_MARKS = ("none", "edge", "random", "cross")


def _texture(rng: np.random.Generator, name: str, rgba: np.ndarray) -> str:
    """A builtin 2D texture in the item's colour, so RGB frames carry edges and surfaces."""
    kind = _TEXTURES[int(rng.integers(len(_TEXTURES)))]
    mark = _MARKS[int(rng.integers(len(_MARKS)))]
    c1 = " ".join(f"{v:.3f}" for v in rgba[:3])
    c2 = " ".join(f"{v:.3f}" for v in np.clip(rgba[:3] * rng.uniform(0.4, 0.8) + rng.uniform(0, 0.2, 3), 0, 1))
    mc = " ".join(f"{v:.3f}" for v in rng.uniform(0, 1, 3))
    return (f'<texture name="{name}" type="2d" builtin="{kind}" width="32" height="32" rgb1="{c1}" rgb2="{c2}" '
            f'mark="{mark}" markrgb="{mc}" random="0.05"/>'
            f'<material name="{name}" texture="{name}" texrepeat="{rng.uniform(1, 4):.2f} {rng.uniform(1, 4):.2f}" '
            f'texuniform="true" specular="0.1"/>')


def _fmt(v) -> str:
    return " ".join(f"{float(x):.4f}" for x in v)


def scene_mjcf(plan: ScenePlan, rng: np.random.Generator, body_xml: str, cameras_xml: str) -> str:
    """The whole MJCF: scene geoms are contype 1 / conaffinity 2, so only body-scene pairs collide."""
    assets, geoms = [], []
    lo, hi = bounds(plan.rooms)
    (cx, cy), (x1, y1) = (lo + hi) / 2, hi - lo
    assets.append(_texture(rng, "floor", np.array([*rng.uniform(0.3, 0.8, 3), 1])))
    assets.append(_texture(rng, "ceiling", np.array([0.9, 0.9, 0.88, 1])))
    geoms.append(f'<geom name="floor" type="plane" pos="{cx:.3f} {cy:.3f} 0" '
                 f'size="{x1 / 2 + 1:.3f} {y1 / 2 + 1:.3f} 0.1" '
                 f'material="floor" contype="1" conaffinity="2"/>')
    geoms.append(f'<geom name="ceiling" type="box" pos="{cx:.3f} {cy:.3f} {CEILING_M + 0.05}" '
                 f'size="{x1 / 2 + 0.2:.3f} {y1 / 2 + 0.2:.3f} 0.05" material="ceiling" contype="1" conaffinity="2"/>')
    for i, it in enumerate(plan.items):
        assets.append(_texture(rng, f"m{i}", it.rgba))
        if it.kind in CYLINDERS:
            shape, size = "cylinder", f"{it.half_size[0]:.4f} {it.half_size[2]:.4f}"
        else:
            shape, size = "box", _fmt(np.maximum(it.half_size, 1e-3))
        geoms.append(f'<geom name="s{i}" type="{shape}" pos="{_fmt(it.center)}" size="{size}" '
                     f'euler="0 0 {it.yaw:.4f}" material="m{i}" contype="1" conaffinity="2"/>')
    lights = "".join(f'<light pos="{cx + dx:.2f} {cy + dy:.2f} {CEILING_M - 0.1}" dir="0 0 -1" directional="false" '
                     f'diffuse="0.35 0.35 0.35" castshadow="false" attenuation="1 0 0"/>'
                     for dx, dy in ((-x1 / 4, -y1 / 4), (x1 / 4, y1 / 4), (-x1 / 4, y1 / 4), (x1 / 4, -y1 / 4)))
    return (f'<mujoco model="{plan.scene_id}"><compiler angle="radian"/>'
            '<option><flag filterparent="disable"/></option>'
            f'<statistic extent="10" center="{cx:.2f} {cy:.2f} 1"/>'
            '<visual><quality offsamples="0" shadowsize="0"/><map znear="0.002" zfar="5"/>'
            '<headlight ambient="0.45 0.45 0.45" diffuse="0.3 0.3 0.3" specular="0 0 0"/>'
            '<global offwidth="256" offheight="256"/></visual>'
            f'<asset>{"".join(assets)}</asset>'
            f'<worldbody>{lights}{"".join(geoms)}{body_xml}{cameras_xml}</worldbody></mujoco>')
