"""Procedural 3-D models of the catalogue's classes, with ground-truth grasp regions.

Every model is composed of convex parts, each labelled with the grasp region (1-3) it belongs to
as the catalogue names them (a mug's rim, body, handle).  The parts are the collision shapes
(convex decomposition by construction, so no CoACD is needed) and the render shapes, and every
face of the combined mesh carries its part's region label.

Object frame: origin at the centre of the footprint on the support, z up, the long axis along x.
Instance parameters (size, proportions, colour, material, texture) are drawn from a seeded
generator within the catalogue's nominal size and the material's colour range; the mass is the
parts' volume times the material's density (times a per-class fill factor for hollow things).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from graspaff.catalogue import ObjectClass, load_catalogue
from graspaff.types import FloatArray

# -- physical and render materials ------------------------------------------------------------

DENSITY = {  # kg / m^3 of the material as a solid
    "plastic": 950.0,
    "rubber": 1100.0,
    "fabric": 300.0,
    "glass": 2400.0,
    "cardboard": 700.0,
    "aluminium": 2700.0,
}
FRICTION = {
    "plastic": 0.6,
    "rubber": 1.0,
    "fabric": 0.9,
    "glass": 0.5,
    "cardboard": 0.7,
    "aluminium": 0.5,
}
TEXTURE_FRICTION = {"smooth": 1.0, "slippery": 0.7, "bumpy": 1.15, "grainy": 1.1, "fluffy": 1.1}
PALETTE = {  # base colours (RGB 0-1) an instance's colour is drawn around
    "plastic": [
        (0.85, 0.15, 0.15),
        (0.15, 0.35, 0.85),
        (0.95, 0.8, 0.1),
        (0.1, 0.6, 0.25),
        (0.95, 0.95, 0.95),
        (0.1, 0.1, 0.1),
    ],
    "rubber": [(0.2, 0.2, 0.2), (0.9, 0.45, 0.1), (0.35, 0.2, 0.6), (0.8, 0.1, 0.3)],
    "fabric": [(0.55, 0.35, 0.2), (0.8, 0.7, 0.55), (0.3, 0.45, 0.7), (0.75, 0.3, 0.4)],
    "glass": [(0.75, 0.9, 0.95), (0.6, 0.85, 0.7), (0.95, 0.95, 0.98)],
    "cardboard": [(0.72, 0.55, 0.35), (0.6, 0.45, 0.3), (0.85, 0.75, 0.55)],
    "aluminium": [(0.78, 0.79, 0.8), (0.65, 0.66, 0.68)],
}


@dataclass(frozen=True)
class RenderStyle:
    """How a material and texture look (feeds a SAPIEN RenderMaterial and a texture)."""

    color: tuple[float, float, float]
    alpha: float = 1.0
    roughness: float = 0.6
    metallic: float = 0.0
    specular: float = 0.3
    transmission: float = 0.0
    noise: float = 0.0  # fine per-texel colour noise (fabric, fluffy)
    speckle: float = 0.0  # dark/light speckle density (grainy)
    bumps: bool = False  # geometric bumps on the visual (bumpy)


def render_style(material: str, texture: str, color: tuple[float, float, float]) -> RenderStyle:
    kw: dict[str, Any] = {}
    if material == "glass":
        kw.update(alpha=0.35, roughness=0.05, specular=0.9, transmission=0.8)
    elif material == "aluminium":
        kw.update(metallic=0.9, roughness=0.25, specular=0.8)
    elif material == "fabric":
        kw.update(roughness=1.0, specular=0.0, noise=0.12)
    elif material == "rubber":
        kw.update(roughness=0.85, specular=0.1)
    elif material == "cardboard":
        kw.update(roughness=0.9, specular=0.05)
    if texture == "fluffy":
        kw.update(roughness=1.0, specular=0.0, noise=max(kw.get("noise", 0.0), 0.18))
    elif texture == "slippery":
        kw.update(roughness=0.05, specular=1.0)
    elif texture == "grainy":
        kw.update(speckle=0.25, roughness=0.95)
    elif texture == "bumpy":
        kw.update(bumps=True)
    return RenderStyle(color=color, **kw)


# -- geometry helpers ----------------------------------------------------------------------------


@dataclass
class Part:
    mesh: trimesh.Trimesh  # convex, object frame
    region: int
    visual_only: bool = False


def hull(points: Any) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def box(extents: Any, center: Any = (0, 0, 0)) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=np.asarray(extents, dtype=float))
    m.apply_translation(center)
    return m


def cyl(
    radius: float,
    z0: float,
    z1: float,
    sections: int = 20,
    xy: Any = (0, 0),
    r1: float | None = None,
) -> trimesh.Trimesh:
    """A (frustum) cylinder along z from z0 to z1, radius ``radius`` (``r1`` at z1)."""
    r1 = radius if r1 is None else r1
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], 1)
    pts = np.concatenate(
        [
            np.column_stack([ring * radius + xy, np.full(sections, z0)]),
            np.column_stack([ring * r1 + xy, np.full(sections, z1)]),
        ]
    )
    return hull(pts)


def rod_x(
    radius: float,
    x0: float,
    x1: float,
    z: float,
    sections: int = 6,
    y: float = 0.0,
    r1: float | None = None,
) -> trimesh.Trimesh:
    """A prism along x (hexagonal by default so it does not roll) centred at height z."""
    r1 = radius if r1 is None else r1
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False) + np.pi / sections
    ring = np.stack([np.cos(a), np.sin(a)], 1)
    p0 = np.column_stack([np.full(sections, x0), ring[:, 0] * radius + y, ring[:, 1] * radius + z])
    p1 = np.column_stack([np.full(sections, x1), ring[:, 0] * r1 + y, ring[:, 1] * r1 + z])
    return hull(np.concatenate([p0, p1]))


def annulus(
    r_in: float,
    r_out: float,
    z0: float,
    z1: float,
    segments: int = 12,
    r_in1: float | None = None,
    r_out1: float | None = None,
    skip: Callable[[float], bool] | None = None,
) -> list[trimesh.Trimesh]:
    """A hollow wall as ``segments`` convex sectors (optionally flaring to r_in1/r_out1 at z1)."""
    r_in1 = r_in if r_in1 is None else r_in1
    r_out1 = r_out if r_out1 is None else r_out1
    out = []
    edges = np.linspace(0, 2 * np.pi, segments + 1)
    for a0, a1 in itertools.pairwise(edges):
        if skip is not None and skip(0.5 * (a0 + a1)):
            continue
        pts = []
        for a in (a0, a1):
            c, s = np.cos(a), np.sin(a)
            for r, z in ((r_in, z0), (r_out, z0), (r_in1, z1), (r_out1, z1)):
                pts.append((r * c, r * s, z))
        out.append(hull(pts))
    return out


def ellipsoid(radii: Any, center: Any, subdivisions: int = 2) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.apply_scale(np.asarray(radii, dtype=float))
    m.apply_translation(center)
    return m


def clip_convex(mesh: trimesh.Trimesh, point: Any, normal: Any) -> trimesh.Trimesh:
    """The part of a convex mesh on the ``normal`` side of the plane (a convex hull)."""
    v = np.asarray(mesh.vertices)
    n = np.asarray(normal, dtype=float)
    d = (v - np.asarray(point, dtype=float)) @ n
    keep = [v[d >= 0]]
    e = mesh.edges_unique
    d0, d1 = d[e[:, 0]], d[e[:, 1]]
    cross = (d0 * d1) < 0
    if np.any(cross):
        t = d0[cross] / (d0[cross] - d1[cross])
        keep.append(v[e[cross, 0]] + t[:, None] * (v[e[cross, 1]] - v[e[cross, 0]]))
    return hull(np.concatenate(keep))


def slice_z(mesh: trimesh.Trimesh, cuts: list[float]) -> list[trimesh.Trimesh]:
    """Cut a convex mesh by horizontal planes into convex slabs, bottom first."""
    pieces = []
    bounds = [-np.inf, *cuts, np.inf]
    for lo, hi in itertools.pairwise(bounds):
        m = mesh
        if np.isfinite(lo):
            m = clip_convex(m, [0, 0, lo], [0, 0, 1])
        if np.isfinite(hi):
            m = clip_convex(m, [0, 0, hi], [0, 0, -1])
        pieces.append(m)
    return pieces


# -- the models ----------------------------------------------------------------------------------


@dataclass
class ObjectModel:
    """One instance: its parts with region labels, material, appearance and mass."""

    cls: ObjectClass
    parts: list[Part]
    material: str
    texture: str
    style: RenderStyle
    friction: float
    mass: float
    params: dict[str, float] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.cls.name

    def collision_parts(self) -> list[Part]:
        return [p for p in self.parts if not p.visual_only]

    def mesh(self) -> tuple[trimesh.Trimesh, np.ndarray]:
        """The combined mesh (object frame) and the region label of every face."""
        parts = self.collision_parts()
        meshes = [p.mesh for p in parts]
        labels = np.concatenate([np.full(len(p.mesh.faces), p.region, np.int32) for p in parts])
        combined: Any = trimesh.util.concatenate(meshes)
        return combined, labels

    def extents(self) -> FloatArray:
        lo = np.min([p.mesh.bounds[0] for p in self.collision_parts()], axis=0)
        hi = np.max([p.mesh.bounds[1] for p in self.collision_parts()], axis=0)
        return np.asarray(hi - lo, dtype=float)

    def region_points(self, region: int, n: int = 400, seed: int = 0) -> FloatArray:
        """Surface samples (object frame) of the faces labelled ``region``, excluding faces
        that lie inside the object (shared by two parts) where cheap to tell."""
        mesh, labels = self.mesh()
        faces = np.nonzero(labels == region)[0]
        if len(faces) == 0:
            return np.zeros((0, 3))
        sub = mesh.submesh([faces], append=True)
        pts, _ = trimesh.sample.sample_surface(sub, n, seed=seed)
        return np.asarray(pts, dtype=float)

    def region_of_points(self, points_obj: FloatArray) -> np.ndarray:
        """The region label of the part surface nearest each point (object frame)."""
        return _region_of_points(self.collision_parts(), points_obj)


def _region_of_points(parts: list[Part], points_obj: FloatArray) -> np.ndarray:
    if len(points_obj) == 0:
        return np.zeros(0, np.int32)
    pts = np.asarray(points_obj, dtype=float)
    d = np.stack([np.abs(_convex_distance(p.mesh, pts)) for p in parts], axis=1)
    return np.array([parts[i].region for i in np.argmin(d, axis=1)], np.int32)


def _convex_distance(mesh: trimesh.Trimesh, pts: FloatArray) -> FloatArray:
    """Signed distance-like measure to a convex part: the largest face-plane offset (exact
    inside and on the surface, a lower bound outside)."""
    n = np.asarray(mesh.face_normals)
    p0 = np.asarray(mesh.triangles[:, 0])
    off = pts @ n.T - np.einsum("ij,ij->i", n, p0)[None, :]
    return np.asarray(off.max(axis=1), dtype=float)


Builder = Callable[
    [np.random.Generator, tuple[float, float, float]], tuple[list[Part], dict[str, float]]
]
FILL: dict[str, float] = {}  # class -> fraction of the solid volume that is material
BUILDERS: dict[str, Builder] = {}


def builder(name: str, fill: float = 1.0) -> Callable[[Builder], Builder]:
    def deco(fn: Builder) -> Builder:
        BUILDERS[name] = fn
        FILL[name] = fill
        return fn

    return deco


def _jit(rng: np.random.Generator, v: float, rel: float = 0.1) -> float:
    return float(v * rng.uniform(1 - rel, 1 + rel))


def _cup_like(
    rng: np.random.Generator,
    size: tuple[float, float, float],
    *,
    handle: bool,
    flare: float = 1.0,
    rim_region: int = 1,
    body_region: int = 2,
    base_region: int = 2,
    max_d: float = 0.078,
) -> tuple[list[Part], dict[str, float]]:
    d = min(_jit(rng, size[0]), max_d)
    h = _jit(rng, size[2])
    r = d / 2
    wall = 0.005
    base = 0.008
    rim_h = min(0.025, 0.25 * h)
    rb = r / flare
    parts = [Part(cyl(rb, 0, base, 20), base_region)]
    r_at = lambda z: rb + (r - rb) * z / h  # noqa: E731
    for m in annulus(
        r_at(base) - wall,
        r_at(base),
        base,
        h - rim_h,
        14,
        r_in1=r_at(h - rim_h) - wall,
        r_out1=r_at(h - rim_h),
    ):
        parts.append(Part(m, body_region))
    for m in annulus(
        r_at(h - rim_h) - wall, r_at(h - rim_h), h - rim_h, h, 14, r_in1=r - wall, r_out1=r
    ):
        parts.append(Part(m, rim_region))
    params = {"diameter": d, "height": h}
    if handle:
        t = 0.012  # handle thickness (tangential)
        reach = _jit(rng, 0.03, 0.15)
        zl, zh = 0.22 * h, 0.80 * h
        x0 = r - 0.004
        x1 = r + reach
        parts += [
            Part(box([x1 - x0, t, 0.01], [(x0 + x1) / 2, 0, zh]), 3),
            Part(box([x1 - x0, t, 0.01], [(x0 + x1) / 2, 0, zl]), 3),
            Part(box([0.01, t, zh - zl + 0.01], [x1, 0, (zl + zh) / 2]), 3),
        ]
        params["handle_reach"] = reach
    return parts, params


@builder("mug", fill=1.0)
def _mug(rng, size):
    return _cup_like(rng, size, handle=True)


@builder("cup")
def _cup(rng, size):
    return _cup_like(rng, size, handle=False, flare=1.15, base_region=3)


@builder("glass")
def _glass(rng, size):
    return _cup_like(rng, size, handle=False, flare=1.1, base_region=3)


@builder("bowl")
def _bowl(rng, size):
    d = _jit(rng, size[0])
    h = _jit(rng, size[2])
    r, rb, wall, rim_h = d / 2, d / 4, 0.005, 0.015
    parts = [Part(cyl(rb, 0, 0.008, 20), 3)]
    r_at = lambda z: rb + (r - rb) * np.sqrt(z / h)  # noqa: E731
    zs = [0.008, 0.5 * (h - rim_h), h - rim_h]
    for z0, z1 in itertools.pairwise(zs):
        parts += [
            Part(m, 2)
            for m in annulus(
                r_at(z0) - wall, r_at(z0), z0, z1, 16, r_in1=r_at(z1) - wall, r_out1=r_at(z1)
            )
        ]
    parts += [
        Part(m, 1)
        for m in annulus(
            r_at(h - rim_h) - wall, r_at(h - rim_h), h - rim_h, h, 16, r_in1=r - wall, r_out1=r
        )
    ]
    return parts, {"diameter": d, "height": h}


def _solid_cylinder(
    rng, size, top: int, body: int, bottom: int, lid_frac: float = 0.15, max_d: float = 0.078
):
    d = min(_jit(rng, size[0]), max_d)
    h = _jit(rng, size[2])
    r = d / 2
    parts = [
        Part(cyl(r * 0.97, 0, lid_frac * h, 24), bottom),
        Part(cyl(r, lid_frac * h, (1 - lid_frac) * h, 24), body),
        Part(cyl(r * 0.97, (1 - lid_frac) * h, h, 24), top),
    ]
    return parts, {"diameter": d, "height": h}


@builder("can", fill=0.25)
def _can(rng, size):
    return _solid_cylinder(rng, size, 1, 2, 3)


@builder("jar", fill=0.3)
def _jar(rng, size):
    return _solid_cylinder(rng, size, 1, 2, 3, lid_frac=0.18)


@builder("bottle", fill=0.12)
def _bottle(rng, size):
    d = min(_jit(rng, size[0]), 0.075)
    h = _jit(rng, size[2])
    r = d / 2
    rn = _jit(rng, 0.014, 0.15)
    zb, zs, zn = 0.12 * h, 0.62 * h, 0.75 * h
    parts = [
        Part(cyl(r * 0.96, 0, zb, 24), 3),
        Part(cyl(r, zb, zs, 24), 2),
        Part(cyl(r, zs, zn, 24, r1=rn), 2),
        Part(cyl(rn, zn, h, 16), 1),
    ]
    return parts, {"diameter": d, "height": h, "neck_radius": rn}


@builder("plate", fill=1.0)
def _plate(rng, size):
    d = _jit(rng, size[0])
    h = _jit(rng, size[2])
    r = d / 2
    parts = [Part(cyl(0.6 * r, 0, 0.006, 24), 3), Part(cyl(0.62 * r, 0.006, 0.012, 24), 2)]
    parts += [Part(m, 1) for m in annulus(0.6 * r, r, 0.006, h, 20, r_in1=0.7 * r)]
    return parts, {"diameter": d, "height": h}


@builder("tape", fill=0.6)
def _tape(rng, size):
    d = _jit(rng, size[0])
    h = _jit(rng, size[2])
    r = d / 2
    rc, rt = 0.38 * r, 0.45 * r
    parts = [Part(m, 3) for m in annulus(rc, rt, 0, h, 12)]
    parts += [Part(m, 2) for m in annulus(rt, 0.8 * r, 0, h, 12)]
    parts += [Part(m, 1) for m in annulus(0.8 * r, r, 0, h, 12)]
    return parts, {"diameter": d, "height": h}


def _three_along_x(
    lengths: tuple[float, float, float],
    makers: tuple[Callable[[float, float], trimesh.Trimesh], ...],
    regions: tuple[int, int, int] = (3, 2, 1),
) -> list[Part]:
    """Parts laid out along x from -L/2: handle-end first (region order given)."""
    total = sum(lengths)
    x = -total / 2
    parts = []
    for length, make, region in zip(lengths, makers, regions, strict=True):
        parts.append(Part(make(x, x + length), region))
        x += length
    return parts


@builder("knife", fill=1.0)
def _knife(rng, size):
    L = _jit(rng, size[0])
    w = _jit(rng, size[1])
    th = _jit(rng, size[2])
    lh, lb = 0.45 * L, 0.05 * L
    parts = _three_along_x(
        (lh, lb, L - lh - lb),
        (
            lambda a, b: box([b - a, w * 0.9, th], [(a + b) / 2, 0, th / 2]),
            lambda a, b: box([b - a, w, th * 0.7], [(a + b) / 2, 0, th * 0.35]),
            lambda a, b: hull(
                np.array(
                    [
                        [a, -w / 2, 0],
                        [a, w / 2, 0],
                        [b, w * 0.1, 0],
                        [a, -w / 2, 0.003],
                        [a, w / 2, 0.003],
                        [b, w * 0.1, 0.003],
                    ]
                )
            ),
        ),
    )
    return parts, {"length": L, "width": w, "thickness": th}


@builder("spoon", fill=1.0)
def _spoon(rng, size):
    L, w, th = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = _three_along_x(
        (0.5 * L, 0.2 * L, 0.3 * L),
        (
            lambda a, b: box([b - a, 0.4 * w, 0.006], [(a + b) / 2, 0, 0.003]),
            lambda a, b: box([b - a, 0.25 * w, 0.005], [(a + b) / 2, 0, 0.0025]),
            lambda a, b: ellipsoid([(b - a) / 2, w / 2, th / 2], [(a + b) / 2, 0, th / 2], 1),
        ),
    )
    return parts, {"length": L, "width": w}


@builder("fork", fill=1.0)
def _fork(rng, size):
    L, w = _jit(rng, size[0]), _jit(rng, size[1])
    parts = _three_along_x(
        (0.5 * L, 0.2 * L, 0.3 * L),
        (
            lambda a, b: box([b - a, 0.4 * w, 0.006], [(a + b) / 2, 0, 0.003]),
            lambda a, b: box([b - a, 0.3 * w, 0.005], [(a + b) / 2, 0, 0.0025]),
            lambda a, b: box([b - a, w, 0.004], [(a + b) / 2, 0, 0.002]),
        ),
    )
    return parts, {"length": L, "width": w}


@builder("toothbrush", fill=1.0)
def _toothbrush(rng, size):
    L, w = _jit(rng, size[0]), _jit(rng, size[1])
    parts = _three_along_x(
        (0.55 * L, 0.3 * L, 0.15 * L),
        (
            lambda a, b: box([b - a, w * 0.8, w * 0.7], [(a + b) / 2, 0, w * 0.35]),
            lambda a, b: box([b - a, w * 0.45, w * 0.45], [(a + b) / 2, 0, w * 0.3]),
            lambda a, b: box([b - a, w * 0.7, w], [(a + b) / 2, 0, w / 2]),
        ),
    )
    return parts, {"length": L, "width": w}


@builder("pen", fill=1.0)
def _pen(rng, size):
    L = _jit(rng, size[0])
    r = _jit(rng, size[1], 0.15) / 2
    parts = _three_along_x(
        (0.22 * L, 0.6 * L, 0.18 * L),
        (
            lambda a, b: rod_x(r * 1.1, a, b, r * 1.1),
            lambda a, b: rod_x(r, a, b, r * 1.1),
            lambda a, b: rod_x(r, a, b, r * 1.1, r1=r * 0.3),
        ),
    )
    return parts, {"length": L, "radius": r}


@builder("screwdriver", fill=1.0)
def _screwdriver(rng, size):
    L = _jit(rng, size[0])
    rh = min(_jit(rng, size[1]), 0.035) / 2
    rs = 0.0045
    parts = _three_along_x(
        (0.45 * L, 0.4 * L, 0.15 * L),
        (
            lambda a, b: rod_x(rh, a, b, rh),
            lambda a, b: rod_x(rs, a, b, rh),
            lambda a, b: rod_x(rs, a, b, rh, r1=0.0015),
        ),
    )
    parts[1] = Part(
        rod_x(rs, parts[0].mesh.bounds[1][0] - 0.005, parts[2].mesh.bounds[0][0], rh), 2
    )
    parts.append(
        Part(box([0.004, 0.008, 0.004], [parts[2].mesh.bounds[1][0] - 0.002, 0, 0.002]), 1)
    )
    return parts, {"length": L, "handle_radius": rh}


@builder("remote", fill=0.5)
def _remote(rng, size):
    # the emitter end (region 1) is the raised IR housing: the slab is not symmetric end to end
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = _layers_x(L, w, h, (3, 2, 1), (0.35, 0.45, 0.2), heights=(1.0, 1.0, 1.25))
    for i in range(6):  # keypad buttons
        x = parts[1].mesh.bounds[0][0] + (i // 2 + 0.7) * 0.2 * L * 0.7
        parts.append(
            Part(
                box([0.01, 0.012, 0.004], [x, (i % 2 - 0.5) * w * 0.45, h + 0.002]),
                2,
                visual_only=True,
            )
        )
    return parts, {"length": L, "width": w, "height": h}


@builder("brush", fill=0.6)
def _brush(rng, size):
    L, w, h = _jit(rng, size[0]), min(_jit(rng, size[1]), 0.06), _jit(rng, size[2])
    parts = _three_along_x(
        (0.5 * L, 0.15 * L, 0.35 * L),
        (
            lambda a, b: box([b - a, 0.5 * w, 0.5 * h], [(a + b) / 2, 0, 0.25 * h]),
            lambda a, b: box([b - a, 0.35 * w, 0.35 * h], [(a + b) / 2, 0, 0.2 * h]),
            lambda a, b: box([b - a, w, h], [(a + b) / 2, 0, h / 2]),
        ),
    )
    return parts, {"length": L, "width": w, "height": h}


@builder("spatula", fill=1.0)
def _spatula(rng, size):
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = _three_along_x(
        (0.45 * L, 0.25 * L, 0.3 * L),
        (
            lambda a, b: box([b - a, 0.45 * w, h], [(a + b) / 2, 0, h / 2]),
            lambda a, b: box([b - a, 0.25 * w, 0.4 * h], [(a + b) / 2, 0, 0.2 * h]),
            lambda a, b: box([b - a, w, 0.15 * h], [(a + b) / 2, 0, 0.075 * h]),
        ),
    )
    return parts, {"length": L, "width": w}


@builder("stapler", fill=0.5)
def _stapler(rng, size):
    # the head (region 1) is a raised housing over the staple channel, 25 % taller than the
    # arm: the stapler is not symmetric end to end
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    hb, ha = 0.3 * h, 0.7 * h
    parts = [
        Part(box([L, w, hb], [0, 0, hb / 2]), 3),
        Part(box([0.7 * L, 0.85 * w, ha], [-0.15 * L, 0, hb + ha / 2]), 2),
        Part(box([0.3 * L, 0.85 * w, 1.25 * ha], [0.35 * L, 0, hb + 1.25 * ha / 2]), 1),
    ]
    return parts, {"length": L, "width": w, "height": h}


@builder("scissors", fill=1.0)
def _scissors(rng, size):
    L, w, th = _jit(rng, size[0]), min(_jit(rng, size[1]), 0.075), _jit(rng, size[2])
    lb = 0.5 * L
    x0 = -L / 2
    xp = x0 + 0.45 * L
    parts = [
        Part(box([lb, 0.018, th * 0.5], [xp + 0.03 + lb / 2 - 0.03, 0.0, th * 0.25]), 1),
        Part(box([lb * 0.9, 0.014, th * 0.5], [xp + lb * 0.45, 0.0, th * 0.75]), 1),
        Part(cyl(0.011, 0, th, 12, xy=(xp, 0.0)), 2),
    ]
    # two loops at the -x end, each four bars of a ring
    for sgn in (-1, 1):
        cx, cy, rr = x0 + 0.22 * L, sgn * w * 0.26, min(0.22 * L, w * 0.5) * 0.5
        bar = 0.007
        parts += [
            Part(box([2 * rr, bar, th], [cx, cy + rr - bar / 2, th / 2]), 3),
            Part(box([2 * rr, bar, th], [cx, cy - rr + bar / 2, th / 2]), 3),
            Part(box([bar, 2 * rr, th], [cx - rr + bar / 2, cy, th / 2]), 3),
            Part(box([xp - (cx + rr) + bar, bar, th], [(cx + rr + xp) / 2, cy * 0.4, th / 2]), 3),
        ]
    return parts, {"length": L, "width": w}


@builder("book", fill=1.0)
def _book(rng, size):
    # stands upright: x = cover width, y = thickness, z = height; the spine at -x
    wdt, th, hgt = _jit(rng, size[1]), min(_jit(rng, size[2]), 0.04), _jit(rng, size[0] * 0.8)
    top, sp = 0.02, 0.02
    parts = [
        Part(box([wdt - sp, th, hgt - top], [sp / 2, 0, (hgt - top) / 2]), 2),
        Part(box([sp, th, hgt - top], [-wdt / 2 + sp / 2, 0, (hgt - top) / 2]), 3),
        Part(box([wdt, th, top], [0, 0, hgt - top / 2]), 1),
    ]
    return parts, {"width": wdt, "thickness": th, "height": hgt}


def _layers_x(
    L: float,
    w: float,
    h: float,
    regions: tuple[int, int, int],
    fr: tuple[float, float, float],
    heights: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> list[Part]:

    def layer(k: float) -> Callable[[float, float], trimesh.Trimesh]:
        return lambda a, b: box([b - a, w, h * k], [(a + b) / 2, 0, h * k / 2])

    return _three_along_x(
        tuple(f * L for f in fr),  # type: ignore[arg-type]
        tuple(layer(k) for k in heights),
        regions,
    )


@builder("sponge", fill=0.08)
def _sponge(rng, size):
    # the scrub side (region 1) is a thinner, denser pad: the block is not symmetric end to end
    L, w, h = _jit(rng, size[0]), min(_jit(rng, size[1]), 0.075), _jit(rng, size[2])
    parts = _layers_x(L, w, h, (3, 2, 1), (0.33, 0.34, 0.33), heights=(1.0, 1.0, 0.75))
    return parts, {"length": L, "width": w, "height": h}


@builder("towel", fill=0.3)
def _towel(rng, size):
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = [
        Part(box([L * 0.8, w, h], [-L * 0.1, 0, h / 2]), 2),
        Part(box([L * 0.2, w, h * 1.15], [L * 0.4, 0, h * 0.575]), 1),
        Part(box([L * 0.8, 0.02, h * 0.5], [-L * 0.1, -w / 2 - 0.01, h * 0.25]), 3),
    ]
    return parts, {"length": L, "width": w, "height": h}


@builder("box", fill=0.15)
def _box(rng, size):
    a = min(_jit(rng, size[0]), 0.075)
    b = min(_jit(rng, size[1]), 0.075)
    h = _jit(rng, size[2])
    lid, base = 0.25 * h, 0.15 * h
    parts = [
        Part(box([a, b, base], [0, 0, base / 2]), 3),
        Part(box([a, b, h - lid - base], [0, 0, base + (h - lid - base) / 2]), 2),
        Part(box([a * 1.02, b * 1.02, lid], [0, 0, h - lid / 2]), 1),
    ]
    return parts, {"length": a, "width": b, "height": h}


@builder("phone", fill=0.8)
def _phone(rng, size):
    # the top edge (region 1) carries a raised camera bar: the slab is not symmetric end to end
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = [
        Part(box([0.8 * L, w, 0.7 * h], [-0.1 * L, 0, 0.35 * h]), 3),
        Part(box([0.8 * L, w * 0.96, 0.3 * h], [-0.1 * L, 0, 0.85 * h]), 2),
        Part(box([0.2 * L, w, 1.3 * h], [0.4 * L, 0, 0.65 * h]), 1),
    ]
    return parts, {"length": L, "width": w, "height": h}


@builder("ball", fill=0.15)
def _ball(rng, size):
    d = min(_jit(rng, size[0]), 0.078)
    r = d / 2
    s = ellipsoid([r, r, r], [0, 0, r], 3)
    lo, mid, hi = slice_z(s, [0.6 * r, 1.4 * r])
    parts = [Part(lo, 3), Part(mid, 2), Part(hi, 1)]
    return parts, {"diameter": d}


@builder("mouse", fill=0.3)
def _mouse(rng, size):
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    s = clip_convex(ellipsoid([L / 2, w / 2, h], [0, 0, 0], 3), [0, 0, 0.002], [0, 0, 1])
    s.apply_translation([0, 0, -0.002])
    # the palm hump sits towards the back (-x): shear the dome, the base stays put
    shear = np.eye(4)
    shear[0, 2] = -0.15 * L / h
    s.apply_transform(shear)
    lo, hi = slice_z(s, [0.45 * h])
    front = clip_convex(hi, [0.1 * L, 0, 0], [1, 0, 0])
    back = clip_convex(hi, [0.1 * L, 0, 0], [-1, 0, 0])
    return [Part(lo, 3), Part(back, 2), Part(front, 1)], {"length": L}


@builder("hammer", fill=0.6)
def _hammer(rng, size):
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    parts = [
        Part(box([0.6 * L, 0.028, h], [-0.15 * L, 0, h / 2]), 3),
        Part(box([0.25 * L, 0.022, 0.8 * h], [0.275 * L, 0, 0.4 * h]), 2),
        Part(box([0.1 * L, w, h], [0.45 * L, 0, h / 2]), 1),
    ]
    return parts, {"length": L, "width": w}


@builder("ladle", fill=0.6)
def _ladle(rng, size):
    L, w, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    rb = w / 2
    cx = L / 2 - rb
    bowl = [Part(cyl(rb * 0.5, 0, 0.006, 16, xy=(cx, 0)), 1)]
    bowl += [
        Part(m.apply_translation([cx, 0, 0]), 1)
        for m in annulus(rb * 0.5, rb * 0.5 + 0.004, 0.0, h * 0.7, 10, r_in1=rb - 0.004, r_out1=rb)
    ]
    x0 = -L / 2
    parts = [
        Part(box([0.55 * L, 0.022, 0.008], [x0 + 0.275 * L, 0, 0.004 + h * 0.5]), 3),
        Part(
            box(
                [cx - rb - (x0 + 0.55 * L), 0.014, 0.006],
                [(cx - rb + x0 + 0.55 * L) / 2, 0, 0.003 + h * 0.55],
            ),
            2,
        ),
        *bowl,
    ]
    # supports under the raised handle so it rests level
    parts.append(Part(box([0.02, 0.022, h * 0.5], [x0 + 0.01, 0, h * 0.25]), 3))
    return parts, {"length": L, "width": w}


@builder("teddy_bear", fill=0.15)
def _teddy(rng, size):
    w, d, h = _jit(rng, size[0]), _jit(rng, size[1]), _jit(rng, size[2])
    legs_h = 0.25 * h
    torso_h = 0.45 * h
    head_r = min(0.15 * h, 0.04)
    parts = [
        Part(cyl(0.18 * w, 0, legs_h, 12, xy=(0, -0.2 * w)), 3),
        Part(cyl(0.18 * w, 0, legs_h, 12, xy=(0, 0.2 * w)), 3),
        Part(
            ellipsoid([d * 0.4, w * 0.35, torso_h / 2], [0, 0, legs_h + torso_h / 2 - 0.01], 2), 2
        ),
        Part(ellipsoid([head_r, head_r, head_r], [0, 0, legs_h + torso_h + head_r - 0.015], 2), 1),
    ]
    return parts, {"height": h}


def build_object(
    name: str,
    seed: int,
    *,
    material: str | None = None,
    texture: str | None = None,
    scale: float = 1.0,
) -> ObjectModel:
    """An instance of catalogue class ``name`` drawn from ``seed`` (unknown names list the
    available classes)."""
    cls = load_catalogue()[name]
    if name not in BUILDERS:  # pragma: no cover - every catalogue class has a builder
        raise KeyError(f"no model for catalogue class {name!r}")
    rng = np.random.default_rng([seed, 1729])
    size = (cls.size_m[0] * scale, cls.size_m[1] * scale, cls.size_m[2] * scale)
    parts, params = BUILDERS[name](rng, size)
    if material is None:
        material = cls.materials[min(int(rng.geometric(0.6)) - 1, len(cls.materials) - 1)]
    if texture is None:
        texture = cls.textures[min(int(rng.geometric(0.6)) - 1, len(cls.textures) - 1)]
    palette = PALETTE[material]
    base = np.array(palette[int(rng.integers(len(palette)))])
    color = tuple(float(c) for c in np.clip(base + rng.normal(0, 0.04, 3), 0, 1))
    style = render_style(material, texture, color)  # type: ignore[arg-type]
    volume = sum(float(p.mesh.volume) for p in parts if not p.visual_only)
    mass = float(np.clip(volume * DENSITY[material] * FILL[name], 0.01, 0.6))
    friction = FRICTION[material] * TEXTURE_FRICTION[texture]
    if style.bumps:
        parts = parts + _bumps(parts, rng)
    return ObjectModel(cls, parts, material, texture, style, friction, mass, params)


def _bumps(parts: list[Part], rng: np.random.Generator, n: int = 24) -> list[Part]:
    """Small visual-only hemispheres scattered on the upper surface (the 'bumpy' texture).
    Each face of a bump is in the grasp region of the surface beneath it, so a bump on the seam
    between two regions is split there: the labels stay a function of the surface position.
    Samples on a face inside the object (where two parts meet) get no bump."""
    solid = [p for p in parts if not p.visual_only]
    mesh: Any = trimesh.util.concatenate([p.mesh for p in solid])
    owner = np.concatenate([np.full(len(p.mesh.faces), i) for i, p in enumerate(solid)])
    pts, faces = trimesh.sample.sample_surface(mesh, n * 3, seed=int(rng.integers(1 << 30)))
    normals = mesh.face_normals[faces]
    keep = normals[:, 2] > -0.2
    out = []
    for p, nrm, i in list(zip(pts[keep], normals[keep], owner[faces][keep], strict=True))[:n]:
        if any(_convex_distance(q.mesh, p[None])[0] < 1e-6 for j, q in enumerate(solid) if j != i):
            continue  # on a face shared with (or buried in) another part
        bump = ellipsoid([0.003] * 3, p + 0.0005 * nrm, 1)
        centres = np.asarray(bump.triangles_center)
        beneath = centres - np.outer((centres - p) @ nrm, nrm)  # on the tangent plane
        face_region = _region_of_points(solid, beneath)
        for region in np.unique(face_region):
            piece: Any = bump.submesh([np.flatnonzero(face_region == region)], append=True)
            out.append(Part(piece, int(region), visual_only=True))
    return out
