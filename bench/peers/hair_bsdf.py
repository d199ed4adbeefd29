#!/usr/bin/env python3
"""Mitsuba 3's `hair` BSDF at the directions pelt's test
`hair_bsdf::tests::matches_mitsuba_3s_hair_bsdf` checks.

    target/peers-venv/bin/python bench/peers/hair_bsdf.py   # (bench/peers/setup.sh makes the venv)

Prints, for each (θo, φo, θi, φi), the value Mitsuba's `eval` returns
(its f·cos, which is pelt's `HairBsdf::eval`). Mitsuba's fibre runs along
its local y axis, the azimuth is atan2(z, x), and the offset h across the
fibre comes from the camera direction: h = sin γ = −cos φo for cos φo > 0.
pelt's fibre runs along x with azimuth atan2(z, y), and takes h itself.
"""

import math

import mitsuba as mi

mi.set_variant("scalar_rgb")
bsdf = mi.load_dict({"type": "hair", "eumelanin": 1.3, "pheomelanin": 0.0, "longitudinal_roughness": 0.3,
                     "azimuthal_roughness": 0.3, "scale_tilt": 2.0, "int_ior": 1.55})
CASES = [(0.3, 1.2, -0.4, 2.5), (0.1, 0.9, -0.1, -2.0), (0.5, 1.4, 0.2, -1.0), (-0.6, 0.6, 0.3, 1.0), (0.0, 1.5, 0.0, 1.57)]


def along_y(theta, phi):
    return mi.Vector3f(math.cos(theta) * math.cos(phi), math.sin(theta), math.cos(theta) * math.sin(phi))


for to, po, ti, pi in CASES:
    si = mi.SurfaceInteraction3f()
    si.n = mi.Vector3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = along_y(to, po)
    f = bsdf.eval(mi.BSDFContext(), si, along_y(ti, pi))
    print(f"([{to}, {po}, {ti}, {pi}], [{', '.join(f'{float(x):.7g}' for x in f)}]),  # h = {-math.cos(po):.4f}")
