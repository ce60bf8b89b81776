"""A Mitsuba 3 BSDF that renders a fitted model on any mesh with texture coordinates.

    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    import btf_srbf.mitsuba
    btf_srbf.mitsuba.register()          # the BSDF plugin "btf_srbf"
    bsdf = {"type": "btf_srbf", "filename": "corduroy.btfm"}

Properties: ``filename`` (the .btfm), ``filter`` (``texels``, ``parameters`` or ``auto``: what the fit
recommends, else texels, as the viewer chooses), ``repeat`` (texture coordinates times this: the
material tiles, as the viewer's --repeat), ``values`` (``linear``, the default: a model of the data's
stored values is decoded from sRGB to linear radiance, an srgb-decoded one is taken as it is;
``as-stored``: the model's values as they are, as the viewer writes them to a float image).

Conventions, as the viewer's (proto/model-format.md): the model's tangent frame is the mesh's shading
frame (x along increasing u, y along increasing v, z the normal), and Mitsuba's v runs up the image
while the model's rows run down it, so texel row 0 is at v = 1. The model's value already includes
the cosine of the light's angle, so it is what eval returns. The sampler's level is the finest (LOD 0:
Mitsuba gives a BSDF no ray footprint), with the viewer's bilinear filtering between texels; the
BSDF samples the cosine-weighted hemisphere.

Written for the scalar variants (the model is evaluated with numpy, one point per call); the
vectorised variants would need the evaluation in Dr.Jit.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .model import Model, read_model


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, None)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def register(name: str = "btf_srbf") -> None:
    """Registers the BSDF plugin under `name` for the current Mitsuba variant (set it first)."""
    import mitsuba as mi

    if not mi.variant() or not mi.variant().startswith("scalar"):
        raise RuntimeError(f"btf_srbf's Mitsuba BSDF needs a scalar variant (scalar_rgb), not {mi.variant()!r}")
    # Mitsuba's types are the variant's, resolved per thread: render threads have none set, so they are
    # taken here, once.
    Color3f, BSDFSample3f, UInt32, warp, BSDFFlags = mi.Color3f, mi.BSDFSample3f, mi.UInt32, mi.warp, mi.BSDFFlags

    class SrbfBSDF(mi.BSDF):
        def __init__(self, props: Any):
            mi.BSDF.__init__(self, props)
            self.model: Model = read_model(props["filename"])
            recommended = self.model.fit.get("viewer_filter")
            self.filter = props["filter"] if props.has_property("filter") else "auto"
            if self.filter == "auto":
                self.filter = recommended if recommended in ("texels", "parameters") else "texels"
            if self.filter not in ("texels", "parameters"):
                raise ValueError(f"btf_srbf: filter must be texels, parameters or auto, got {self.filter!r}")
            self.repeat = float(props["repeat"]) if props.has_property("repeat") else 1.0
            values = props["values"] if props.has_property("values") else "linear"
            if values not in ("linear", "as-stored"):
                raise ValueError(f"btf_srbf: values must be linear or as-stored, got {values!r}")
            self.decode = values == "linear" and self.model.color == "stored"
            flags = BSDFFlags.GlossyReflection | BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _value(self, si: Any, light: Any) -> Any:
            view = si.wi
            if view.z <= 0 or light.z <= 0:
                return Color3f(0.0)
            u = float(si.uv.x) * self.repeat
            v = (1.0 - float(si.uv.y)) * self.repeat
            rgb = self.model.filtered(u, v, 0.0, [light.x, light.y, light.z], [view.x, view.y, view.z], self.filter)[0]
            if self.decode:
                rgb = srgb_to_linear(rgb)
            return Color3f(float(rgb[0]), float(rgb[1]), float(rgb[2]))

        def sample(self, ctx: Any, si: Any, sample1: Any, sample2: Any, active: Any = True):
            wo = warp.square_to_cosine_hemisphere(sample2)
            bs = BSDFSample3f()
            bs.wo = wo
            bs.pdf = warp.square_to_cosine_hemisphere_pdf(wo)
            bs.eta = 1.0
            bs.sampled_type = UInt32(+BSDFFlags.GlossyReflection)
            bs.sampled_component = 0
            if bs.pdf <= 0:
                return bs, Color3f(0.0)
            return bs, self._value(si, wo) / bs.pdf

        def eval(self, ctx: Any, si: Any, wo: Any, active: Any = True):
            return self._value(si, wo)

        def pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True):
            return warp.square_to_cosine_hemisphere_pdf(wo) if si.wi.z > 0 else 0.0

        def eval_pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def to_string(self) -> str:
            m = self.model
            return f"SrbfBSDF[J={m.lobes} K={m.modes} {m.reparam}, filter {self.filter}, repeat {self.repeat}]"

    mi.register_bsdf(name, lambda props: SrbfBSDF(props))
