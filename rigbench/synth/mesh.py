"""Skinned tube meshes around a joint tree, one connected piece per component.

Each joint of a component gets a ring of vertices around it; consecutive
rings along a bone are joined by a quad strip, with a middle ring per bone.
A branch starts from its parent's ring (so a limb shares vertices with the
torso it grows out of), a leaf ends in a cap that reaches past the joint (so
every leaf lies inside its mesh), and a component with several chains that
hang off joints outside it (hair strands off the head, skirt strands off
the hips) joins them at one hub vertex inside the parent. Components never
share vertices, so body, hair and clothes are separate connected pieces,
as in real characters.

Skin weights blend linearly along each bone: a bone's middle ring belongs to
the bone's parent joint, the ring at a joint is half parent, half joint, a
leaf's cap belongs to the leaf. Every vertex's weights sum to exactly 1.
"""

from __future__ import annotations

import numpy as np

from .rig import unit

__all__ = ["tube_mesh"]


def _perpendicular(t: np.ndarray) -> np.ndarray:
    axis = np.eye(3)[int(np.argmin(np.abs(t)))]
    return unit(np.cross(t, axis))


class _Mesh:
    """Records rings, points, strips and fans; builds all arrays at once in ``arrays``."""

    def __init__(self, sides: int) -> None:
        self.sides = sides
        self.n = 0
        self.rings: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]] = []  # start, c, t, u, r
        self.points: list[tuple[int, np.ndarray]] = []
        self.skin: list[tuple[int, int, int, float]] = []  # start, count, joint, weight
        self.strips: list[tuple[int, int]] = []
        self.fans: list[tuple[int, int, bool]] = []

    def _weights(self, start: int, count: int, weights: dict[int, float]) -> None:
        for joint, w in weights.items():
            self.skin.append((start, count, joint, w))

    def ring(self, center, t, u, radius, weights) -> int:
        start = self.n
        self.rings.append((start, np.asarray(center, float), t, u, float(radius)))
        self.n += self.sides
        self._weights(start, self.sides, weights)
        return start

    def point(self, p, weights) -> int:
        self.points.append((self.n, np.asarray(p, float)))
        self._weights(self.n, 1, weights)
        self.n += 1
        return self.n - 1

    def strip(self, a: int, b: int) -> None:
        self.strips.append((a, b))

    def fan(self, center: int, ring: int, outward: bool) -> None:
        self.fans.append((center, ring, outward))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        s = self.sides
        j = np.arange(s)
        j1 = (j + 1) % s
        verts = np.empty((self.n, 3))
        if self.rings:
            start = np.array([r[0] for r in self.rings])
            c = np.array([r[1] for r in self.rings])
            t = np.array([r[2] for r in self.rings])
            u = np.array([r[3] for r in self.rings])
            rad = np.array([r[4] for r in self.rings])[:, None, None]
            v = np.cross(t, u)
            angle = np.linspace(0, 2 * np.pi, s, endpoint=False)[None, :, None]
            ring_pts = c[:, None] + rad * (np.cos(angle) * u[:, None] + np.sin(angle) * v[:, None])
            verts[(start[:, None] + j).ravel()] = ring_pts.reshape(-1, 3)
        for k, p in self.points:
            verts[k] = p
        faces = []
        if self.strips:
            a, b = (np.array(x)[:, None] for x in zip(*self.strips))
            faces.append(np.stack([a + j, a + j1, b + j1], -1).reshape(-1, 3))
            faces.append(np.stack([a + j, b + j1, b + j], -1).reshape(-1, 3))
        if self.fans:
            cen, ring, out = (np.array(x)[:, None] for x in zip(*self.fans))
            first, second = np.where(out, ring + j1, ring + j), np.where(out, ring + j, ring + j1)
            faces.append(np.stack([np.broadcast_to(cen, first.shape), first, second], -1).reshape(-1, 3))
        st, cnt, jt, wt = (np.array(x) for x in zip(*self.skin))
        sv = np.repeat(st, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        sj, sw = np.repeat(jt, cnt), np.repeat(wt, cnt)
        order = np.lexsort((sj, sv))
        skin = (sv[order].astype(np.int32), sj[order].astype(np.int32), sw[order].astype(np.float32))
        return verts, np.concatenate(faces).astype(np.int32), skin


def tube_mesh(
    joints: np.ndarray, parents: np.ndarray, comps: np.ndarray, radii: np.ndarray, sides: int = 6
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Tubes around the bones of each component.

    joints (J, 3), parents (J,) with parents[k] < k, comps (J,) component per
    joint, radii (J,) tube radius at each joint. Returns vertices (V, 3)
    float64, faces (F, 3) int32 and the sparse skin (vertex (N,), joint
    (N,), weight (N,)), weights summing to 1 per vertex.
    """
    joints = np.asarray(joints, float)
    n_joints = len(joints)
    has_child_in_comp = np.zeros(n_joints, bool)
    for k in range(1, n_joints):
        if comps[parents[k]] == comps[k]:
            has_child_in_comp[parents[k]] = True
    first_child = {}
    for k in range(n_joints - 1, 0, -1):
        first_child[int(parents[k])] = k
    mesh = _Mesh(sides)
    rings: dict[int, int] = {}  # joint -> first vertex of its ring
    frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # joint -> (tangent, u)
    hubs: dict[int, int] = {}
    starts_per_comp: dict[int, list[int]] = {}
    for k in range(n_joints):
        p = int(parents[k])
        if p < 0 or comps[p] != comps[k]:
            starts_per_comp.setdefault(int(comps[k]), []).append(k)
    for c, starts in starts_per_comp.items():
        if len(starts) > 1:
            anchors = [joints[parents[s]] if parents[s] >= 0 else joints[s] for s in starts]
            owner = int(parents[starts[0]]) if parents[starts[0]] >= 0 else starts[0]
            hubs[c] = mesh.point(np.mean(anchors, axis=0), {owner: 1.0})
    for k in range(n_joints):
        p, c, r = int(parents[k]), int(comps[k]), float(radii[k])
        pos = joints[k]
        if p >= 0 and comps[p] == c:
            t_prev, u_prev = frames[p]
            t = unit(pos - joints[p]) if np.linalg.norm(pos - joints[p]) > 1e-9 else t_prev
            u = u_prev - np.dot(u_prev, t) * t
            u = unit(u) if np.linalg.norm(u) > 1e-6 else _perpendicular(t)
            mid = mesh.ring((joints[p] + pos) / 2, t, u, (float(radii[p]) + r) / 2, {p: 1.0})
            mesh.strip(rings[p], mid)
            ring = mesh.ring(pos, t, u, r, {p: 0.5, k: 0.5})
            mesh.strip(mid, ring)
        else:
            if p >= 0 and np.linalg.norm(pos - joints[p]) > 1e-9:
                t = unit(pos - joints[p])
            elif k in first_child and np.linalg.norm(joints[first_child[k]] - pos) > 1e-9:
                t = unit(joints[first_child[k]] - pos)
            else:
                t = np.array([0.0, 1.0, 0.0])
            u = _perpendicular(t)
            ring = mesh.ring(pos, t, u, r, {p: 0.5, k: 0.5} if p >= 0 else {k: 1.0})
            if c in hubs:
                mesh.fan(hubs[c], ring, outward=False)
            else:
                cap = mesh.point(pos - t * r * 0.6, {p: 0.5, k: 0.5} if p >= 0 else {k: 1.0})
                mesh.fan(cap, ring, outward=False)
        rings[k] = ring
        frames[k] = (t, u)
        if not has_child_in_comp[k]:
            # The cap reaches past the leaf so that the leaf is inside the tube.
            end = mesh.ring(pos + t * r * 0.5, t, u, r * 0.8, {k: 1.0})
            mesh.strip(ring, end)
            tip = mesh.point(pos + t * r, {k: 1.0})
            mesh.fan(tip, end, outward=True)
    return mesh.arrays()
