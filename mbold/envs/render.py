"""Fast 64x64 offscreen rendering of the Sawyer scenes.

Meta-World's default offscreen path (shadows, 4x multisampling, reflections) is slow
on a software (Mesa) renderer; at 64x64 the cost is the triangle count of the
Sawyer meshes, not the pixels. The fast
path turns shadows, reflections, the skybox and multisampling off and replaces
each visual mesh by a vertex-clustered copy (``decimate``). Visual meshes of the
Sawyer never collide and carry no inertia (Meta-World computes inertia from
geom groups 4-5 only), so the physics of the decimated model is unchanged;
``benchmarks/render.py`` measures the speed and the PSNR against the full path.
"""
from __future__ import annotations

import mbold  # noqa: F401  (selects the EGL backend before mujoco loads)

import atexit
import pathlib
import weakref

import mujoco
import numpy as np

_OPEN = weakref.WeakSet()


def _close_all() -> None:
    """Free GL contexts before MuJoCo's own exit hook tears the EGL display down."""
    for camera in list(_OPEN):
        camera.close()


def read_stl(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (F, 3) of a binary STL file."""
    raw = open(path, "rb").read()
    count = int(np.frombuffer(raw, np.uint32, 1, 80)[0])
    if len(raw) != 84 + 50 * count:
        raise ValueError(f"{path}: not a binary STL file ({len(raw)} bytes for {count} triangles)")
    rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    corners = np.frombuffer(raw, rec, count, 84)["v"].reshape(-1, 3).astype(np.float64)
    verts, faces = np.unique(corners, axis=0, return_inverse=True)
    return verts, faces.reshape(-1, 3)


def decimate(verts: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: merge the vertices that fall in one cubic cell of side
    ``cell`` into their mean and drop the triangles that collapse."""
    keys = np.floor((verts - verts.min(0)) / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, cluster, verts)
    merged /= counts[:, None]
    tri = cluster[faces]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    used = np.unique(tri)
    remap = np.full(len(merged), -1)
    remap[used] = np.arange(len(used))
    return merged[used], remap[tri]


def decimate_meshes(spec: mujoco.MjSpec, cell: float, min_faces: int = 200) -> None:
    """Replace every file mesh of ``spec`` with more than ``min_faces`` triangles by
    its vertex-clustered copy, in place."""

    base = pathlib.Path(spec.modelfiledir) / (spec.meshdir or "")
    for mesh in spec.meshes:
        if not mesh.file.lower().endswith(".stl"):
            continue
        verts, faces = read_stl(base / mesh.file)
        if len(faces) <= min_faces:
            continue
        verts = verts * np.asarray(mesh.scale)
        small_v, small_f = decimate(verts, faces, cell)
        if len(small_f) < 4:
            continue
        mesh.file = ""
        mesh.scale = [1.0, 1.0, 1.0]
        mesh.uservert = small_v.astype(np.float32).ravel().tolist()
        mesh.userface = small_f.astype(np.int32).ravel().tolist()


QUALITIES = ("fast", "shadows", "full")


class Camera:
    """Offscreen renderer for one fixed camera of a compiled model.

    quality:
      ``fast``    the study's path: no shadows, reflections, skybox or
                  multisampling; anti-aliased by rendering at twice the size and
                  averaging 2x2 blocks;
      ``shadows`` the fast path plus the scene's shadows from a 128x128 shadow map;
      ``full``    the model's own settings (Meta-World: 4096 shadow map, 4x
                  multisampling, reflections).
    """

    def __init__(self, model: mujoco.MjModel, camera: str, size: int = 64, quality: str = "fast"):
        if quality not in QUALITIES:
            raise ValueError(f"unknown render quality {quality!r}; expected one of {QUALITIES}")
        self.renderer = None
        self.size = size
        self.supersample = 1 if quality == "full" else 2
        if quality != "full":
            model.vis.quality.offsamples = 0
            model.vis.quality.shadowsize = 128
        side = size * self.supersample
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, side)
        model.vis.global_.offheight = max(model.vis.global_.offheight, side)
        self.renderer = mujoco.Renderer(model, side, side)
        self.camera = camera
        if not _OPEN:  # registered after mujoco's EGL hook, so that it runs before it
            atexit.unregister(_close_all)
            atexit.register(_close_all)
        _OPEN.add(self)
        if quality != "full":
            flags = self.renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = quality == "shadows"
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera)
        img = self.renderer.render()
        if self.supersample == 1:
            return img
        k, n = self.supersample, self.size
        blocks = img.reshape(n, k, n, k, 3).astype(np.uint16).sum((1, 3))
        return ((blocks + k * k // 2) // (k * k)).astype(np.uint8)

    def close(self) -> None:
        if self.renderer is not None:
            try:
                self.renderer.close()
            except Exception:  # the GL context may already be gone at interpreter exit
                pass
            self.renderer = None

    __del__ = close
