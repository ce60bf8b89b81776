"""The SRBF model file (``.btfm``, proto/model-format.md): reading, checking and evaluating.

The evaluation is the project's formula (shaders/srbf_common.glsl, compute/model/srbf_model.h) in
float64 on the file's float32 (or half) plane values, as the C++ twin PlaneModel evaluates a texel:

    psi_k = v / sqrt(|v|^2 + 1e-10), v = cos(alpha_k) wi + sin(alpha_k) wo
            (mode 0 of the mirror family: (-wi.x, -wi.y, wi.z))
    xi_jk = c / sqrt(|c|^2 + 1e-12) for the stored centre c
    T     = sum_j F_j exp(sum_k lambda_jk (psi_k . xi_jk - 1))

Directions are unit vectors in the tangent frame (x along the image's rows, y up the image, z the
normal), pointing away from the surface. Renderers clamp T at 0; ``evaluate`` returns it unclamped
unless asked.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np
import xxhash

MAGIC = b"BTFSRBF\0"
FORMAT_VERSION = 1
PSI_EPS = 1e-10  # srbf_layout.h: SRBF_PSI_EPS
XI_EPS = 1e-12  # SRBF_XI_EPS
LAMBDA_MIN, LAMBDA_MAX = 0.01, 1000.0
REPARAMS = ("optimal", "halfway", "mirror")


class ModelError(ValueError):
    """A file that is not a valid model; the message names the file and what is wrong."""


@dataclass
class Level:
    """One mip level: ``planes`` has shape (plane count, height, width, 4), float32 (the file's values)."""

    width: int
    height: int
    rms: float
    planes: np.ndarray


@dataclass
class Model:
    """A fitted model: J lobes, K modes, its levels (finest first) and the header's other fields."""

    lobes: int
    modes: int
    reparam: str
    precision: str
    color: str
    first_level: int
    levels: list[Level]
    source: dict[str, Any] = field(default_factory=dict)
    fit: dict[str, Any] = field(default_factory=dict)
    software: str = ""

    @property
    def plane_count(self) -> int:
        return 1 + self.lobes * (1 + self.modes)

    def evaluate(self, level: int, x: Any, y: Any, wi: Any, wo: Any, clamp: bool = False) -> np.ndarray:
        """The model's RGB value at texels (x, y) of model level ``level`` (0: its finest) for the
        direction pairs (wi, wo). ``x`` and ``y`` are integer arrays of shape (N,) (or scalars), ``wi``
        and ``wo`` arrays of shape (N, 3) (or (3,)): one direction pair per texel. Returns (N, 3)
        float64; ``clamp``: at 0, as renderers show it."""
        if not 0 <= level < len(self.levels):
            raise IndexError(f"model level {level} does not exist (the model has levels 0..{len(self.levels) - 1})")
        lv = self.levels[level]
        (x, y), wi, wo = _points([x, y], np.int64, wi, wo)
        if np.any((x < 0) | (x >= lv.width) | (y < 0) | (y >= lv.height)):
            raise IndexError(f"texels outside model level {level} ({lv.width}x{lv.height})")
        t = lv.planes[:, y, x, :].astype(np.float64)  # (planes, N, 4)
        return self._evaluate_planes(t, wi, wo, clamp)

    def filtered(self, u: Any, v: Any, lod: Any, wi: Any, wo: Any, filter: str = "texels") -> np.ndarray:
        """What a renderer shows at texture coordinates (u, v) and level of detail ``lod`` (0: the
        model's finest level, clamped to its levels) for the direction pairs (wi, wo): the viewer's
        filtering (compute/model/model_filter.h). The sampler's taps are bilinear in each of the two
        levels around ``lod`` (texel i of a level of width W centred at (i + 0.5) / W, REPEAT) and linear
        between them; ``texels`` evaluates the model at each tap, clamps it at 0 and blends the colours
        (exact); ``parameters`` blends the planes and evaluates once (centres renormalised), clamped.
        Arrays of shape (N,) and (N, 3) (or scalars and (3,)); returns (N, 3) float64."""
        if filter not in ("texels", "parameters"):
            raise ValueError(f"filter must be 'texels' or 'parameters', got {filter!r}")
        (u, v, lod), wi, wo = _points([u, v, lod], np.float64, wi, wo)
        n = len(u)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v)) and np.all(np.isfinite(lod))):
            raise ValueError("sampler coordinates must be finite")
        top = len(self.levels) - 1
        clamped = np.clip(lod, 0.0, top)
        low = np.floor(clamped).astype(np.int64)
        between = clamped - low
        blend = np.zeros((self.plane_count, n, 4)) if filter == "parameters" else None
        rgb = np.zeros((n, 3))
        for step, level_weight in ((0, 1.0 - between), (1, between)):
            level_of = low + step
            use = (level_of <= top) & (level_weight > 0)
            for level in np.unique(level_of[use]):
                rows = np.nonzero(use & (level_of == level))[0]
                lv = self.levels[int(level)]
                cx, cy = u[rows] * lv.width - 0.5, v[rows] * lv.height - 0.5
                fx, fy = np.floor(cx), np.floor(cy)
                wx, wy = cx - fx, cy - fy
                for dx, dy, w in ((0, 0, (1 - wx) * (1 - wy)), (1, 0, wx * (1 - wy)), (0, 1, (1 - wx) * wy), (1, 1, wx * wy)):
                    x = np.mod(fx + dx, lv.width).astype(np.int64)
                    y = np.mod(fy + dy, lv.height).astype(np.int64)
                    weight = w * level_weight[rows]
                    t = lv.planes[:, y, x, :].astype(np.float64)
                    if blend is not None:
                        blend[:, rows, :] += weight[None, :, None] * t
                    else:
                        rgb[rows] += weight[:, None] * self._evaluate_planes(t, wi[rows], wo[rows], clamp=True)
        if blend is not None:
            return self._evaluate_planes(blend, wi, wo, clamp=True)
        return rgb

    def _evaluate_planes(self, t: np.ndarray, wi: np.ndarray, wo: np.ndarray, clamp: bool) -> np.ndarray:
        J, K = self.lobes, self.modes
        alpha = t[0, :, :K]  # (N, K)
        a, b = np.cos(alpha)[..., None], np.sin(alpha)[..., None]
        v = a * wi[:, None, :] + b * wo[:, None, :]  # (N, K, 3)
        psi = v / np.sqrt(np.sum(v * v, axis=-1, keepdims=True) + PSI_EPS)
        if self.reparam == "mirror":
            psi[:, 0, :] = np.stack([-wi[:, 0], -wi[:, 1], wi[:, 2]], axis=-1)
        stride = 1 + K
        amplitude = t[1::stride][:J, :, :3]  # (J, N, 3)
        centre = np.stack([t[2 + k::stride][:J] for k in range(K)], axis=1)  # (J, K, N, 4)
        xyz = centre[..., :3]
        xi = xyz / np.sqrt(np.sum(xyz * xyz, axis=-1, keepdims=True) + XI_EPS)
        lam = centre[..., 3]
        cosines = np.einsum("nkc,jknc->jkn", psi, xi)
        exponent = np.sum(lam * (cosines - 1.0), axis=1)  # (J, N)
        rgb = np.einsum("jn,jnc->nc", np.exp(exponent), amplitude)
        return np.maximum(rgb, 0.0) if clamp else rgb


def _points(scalars: list[Any], dtype: Any, wi: Any, wo: Any) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """The arguments of evaluate and filtered as N points: each of `scalars` of shape (N,) (or a scalar),
    wi and wo of shape (N, 3) (or (3,)), broadcast to the longest."""
    columns = [np.atleast_1d(np.asarray(a, dtype=dtype)) for a in scalars]
    wi, wo = (np.atleast_2d(np.asarray(w, dtype=np.float64)) for w in (wi, wo))
    n = max(*(len(c) for c in columns), len(wi), len(wo))
    return [np.broadcast_to(c, (n,)) for c in columns], np.broadcast_to(wi, (n, 3)), np.broadcast_to(wo, (n, 3))


def _fail(where: str, what: str) -> None:
    raise ModelError(f"{where}: {what}")


def _align(n: int) -> int:
    return (n + 15) // 16 * 16


def read_model(path: str | PathLike[str]) -> Model:
    """Reads and checks a model file as the project's reader does: magic, version, header, sizes,
    checksum (XXH3-64), finite values, unit centres (within 1e-3), bandwidths in [0.01, 1000]."""
    where = str(path)
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 24:
        _fail(where, f"truncated ({len(data)} bytes is less than a header)")
    if data[:8] != MAGIC:
        _fail(where, "not an SRBF model file (bad magic)")
    version, header_length = struct.unpack_from("<II", data, 8)
    if version != FORMAT_VERSION:
        _fail(where, f"format version {version} is not supported (this reader reads {FORMAT_VERSION})")
    if 16 + header_length + 8 > len(data):
        _fail(where, f"truncated (the header says {header_length} bytes of header)")
    (stored,) = struct.unpack_from("<Q", data, len(data) - 8)
    if xxhash.xxh3_64_intdigest(data[:-8]) != stored:
        _fail(where, "checksum mismatch (the file is corrupt)")
    try:
        h = json.loads(data[16:16 + header_length].decode("utf-8"))
        if h["format"] != "btf-srbf-model":
            _fail(where, "header format is not btf-srbf-model")
        lobes, modes, reparam, precision = int(h["lobes"]), int(h["modes"]), h["reparam"], h["precision"]
        level_sizes = [(int(l["width"]), int(l["height"]), float(l["rms"])) for l in h["levels"]]
        planes = int(h["planes"])
        color, first_level = h["color"], int(h["first_level"])
        source, fit, software = h["source"], h["fit"], h.get("software", "")
    except (KeyError, TypeError, ValueError, UnicodeDecodeError) as e:
        raise ModelError(f"{where}: malformed header ({e!r})") from None
    if not (1 <= lobes <= 64 and 1 <= modes <= 4):
        _fail(where, f"J={lobes} K={modes} is out of range (1..64, 1..4)")
    if reparam not in REPARAMS:
        _fail(where, f"unknown reparam {reparam!r}")
    if precision not in ("fp32", "fp16"):
        _fail(where, f"unknown precision {precision!r}")
    if planes != 1 + lobes * (1 + modes):
        _fail(where, f"header says {planes} planes, J={lobes} K={modes} has {1 + lobes * (1 + modes)}")
    if not level_sizes:
        _fail(where, "the model has no levels")
    if color not in ("stored", "srgb-decoded"):
        _fail(where, f'color must be "stored" or "srgb-decoded", got "{color}"')
    dtype = np.dtype("<f4") if precision == "fp32" else np.dtype("<f2")
    offset = _align(16 + header_length)
    levels = []
    for i, (w, hgt, rms) in enumerate(level_sizes):
        if not (0 < w <= 65536 and 0 < hgt <= 65536):
            _fail(where, f"level {i} size {w}x{hgt} is not plausible")
        if i > 0:
            up = levels[-1]
            if (w, hgt) != (max(1, up.width // 2), max(1, up.height // 2)):
                _fail(where, f"level {i} is {w}x{hgt}, not half of level {i - 1} ({up.width}x{up.height})")
        count = planes * w * hgt * 4
        if offset + count * dtype.itemsize + 8 > len(data):
            _fail(where, f"truncated in level {i} ({len(data)} bytes, the header describes more)")
        values = np.frombuffer(data, dtype=dtype, count=count, offset=offset).astype(np.float32)
        levels.append(Level(w, hgt, rms, values.reshape(planes, hgt, w, 4)))
        offset = _align(offset + count * dtype.itemsize)
    if offset + 8 != len(data):
        _fail(where, f"{len(data) - offset - 8} unexpected bytes after the last level")
    model = Model(lobes, modes, reparam, precision, color, first_level, levels, source, fit, software)
    for i, lv in enumerate(levels):
        if not np.all(np.isfinite(lv.planes)):
            _fail(where, f"level {i} holds non-finite values")
        centres = np.concatenate([lv.planes[2 + k::1 + modes][:lobes] for k in range(modes)])
        lengths = np.sqrt(np.sum(centres[..., :3].astype(np.float64) ** 2, axis=-1))
        if np.any(np.abs(lengths - 1) > 1e-3):
            _fail(where, f"level {i} has a lobe centre that is not of unit length")
        bandwidth = centres[..., 3]
        if np.any((bandwidth < LAMBDA_MIN * (1 - 1e-3)) | (bandwidth > LAMBDA_MAX * (1 + 1e-3))):
            _fail(where, f"level {i} has a bandwidth outside [{LAMBDA_MIN}, {LAMBDA_MAX}]")
    return model
