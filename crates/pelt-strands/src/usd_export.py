# pelt's USD reader, run by pelt-strands (src/usd.rs) as `python -c`.
#
# Pixar's own usd-core opens the stage (.usda, .usdc, .usdz, with all
# composition), resolves every attribute and transform (at the time code
# given, else the default), and this script
# writes what pelt needs to stdout, without judging it:
#
#   b"PELTUSD1" | u64 LE header length | JSON header | raw little-endian arrays
#
# The Rust side checks every length and value and evaluates the splines,
# so that all formats share one set of checks. This script only reports
# what it alone can know: a file USD cannot open, a missing prim, a prim
# of the wrong type. Those go to stderr as one line, exit code 3; a
# Python without usd-core exits with code 4.
import json
import os
import re
import struct
import sys


def fail(code, message):
    sys.stderr.write(message.replace("\n", " ").strip() + "\n")
    sys.exit(code)


def usd_error(e, path):
    """The first of USD's error lines, without its C++ source location."""
    text = str(e)
    for part in text.split("\n\tError in "):
        if " : '" in part:
            msg = part.split(" : '", 1)[1].rstrip().rstrip("'")
            # 'Sdf_TextFileFormatParser::ListValueClose' reads better than the mangled name.
            msg = re.sub(r"pxrInternal_v[0-9_]+__pxrReserved__::", "", msg)
            # A parse error starts with the file's path: pelt adds its own.
            for prefix in (path + ":", os.path.abspath(path) + ":"):
                if msg.startswith(prefix):
                    return msg[len(prefix):]
            return msg
    return text.strip()


def main():
    path = sys.argv[1]
    want = sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] else None
    at = float(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] else None
    try:
        import numpy as np
        from pxr import Gf, Tf, Usd, UsdGeom
    except ImportError as e:
        fail(4, f"reading USD needs Pixar's usd-core and numpy in {sys.executable} "
                f"(pip install usd-core numpy, or set PELT_PYTHON to a Python that has them): {e}")

    try:
        stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
    except Tf.ErrorException as e:
        fail(3, usd_error(e, path))
    if stage is None:
        fail(3, "USD could not open the file")

    blobs = []
    size = [0]

    def blob(array, dtype, width):
        a = np.ascontiguousarray(np.asarray(array, dtype=dtype).reshape(-1))
        offset = size[0]
        blobs.append(a.tobytes())
        size[0] += a.nbytes
        return [offset, int(a.size // width)]

    # The time asked for; else the default value, and for an attribute with
    # only time samples its earliest one, as a renderer with no frame set would.
    time = Usd.TimeCode(at) if at is not None else Usd.TimeCode.Default()

    def when(attr):
        if at is None and attr.Get(time) is None and attr.GetNumTimeSamples() > 0:
            return Usd.TimeCode.EarliestTime()
        return time

    def value(attr):
        if not attr or not attr.HasValue():
            return None
        return attr.Get(when(attr))

    def primvar(prim, name, fallback_attr=None):
        """(values, interpolation), interpolation None for the fallback attribute."""
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
        if pv and pv.HasAuthoredValue():
            return pv.ComputeFlattened(when(pv.GetAttr())), str(pv.GetInterpolation())
        if fallback_attr is not None and fallback_attr.HasAuthoredValue():
            return value(fallback_attr), None
        return None, None

    def matrix(m):
        return [float(m[r][c]) for r in range(4) for c in range(4)]

    def curve_set(prim, to_world, instances=None):
        curves = UsdGeom.BasisCurves(prim)
        counts = value(curves.GetCurveVertexCountsAttr())
        points = value(curves.GetPointsAttr())
        widths, widths_interp = primvar(prim, "widths", curves.GetWidthsAttr())
        if widths is not None and widths_interp is None:
            widths_interp = str(curves.GetWidthsInterpolation())
        colors, colors_interp = primvar(prim, "displayColor")
        entry = {
            "prim": str(prim.GetPath()),
            "type": str(curves.GetTypeAttr().Get()),
            "basis": str(curves.GetBasisAttr().Get()),
            "wrap": str(curves.GetWrapAttr().Get()),
            "counts": None if counts is None else blob(counts, "<i8", 1),
            "points": None if points is None else blob(points, "<f4", 3),
            "widths": None if widths is None else {"data": blob(widths, "<f4", 1), "interpolation": widths_interp},
            "colors": None if colors is None else {"data": blob(colors, "<f4", 3), "interpolation": colors_interp},
            "matrix": matrix(to_world),
            "instances": instances,
        }
        return entry

    def drawn(prim):
        img = UsdGeom.Imageable(prim)
        if img.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            return False
        # Guides and proxies are not rendered, as in every USD renderer.
        return img.ComputePurpose() in (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)

    root = stage.GetPseudoRoot()
    if want is not None:
        root = stage.GetPrimAtPath(want)
        if not root or not root.IsValid():
            fail(3, f"prim {want}: no such prim in the file")
    cache = UsdGeom.XformCache(time)
    sets, warnings, seen_types = [], [], set()
    it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
    for prim in it:
        if prim.IsA(UsdGeom.PointInstancer):
            inst = UsdGeom.PointInstancer(prim)
            targets = inst.GetPrototypesRel().GetForwardedTargets()
            xforms = inst.ComputeInstanceTransformsAtTime(time, time)
            ids = value(inst.GetProtoIndicesAttr())
            if at is None and (ids is None or not xforms):
                xforms = inst.ComputeInstanceTransformsAtTime(Usd.TimeCode.EarliestTime(), Usd.TimeCode.EarliestTime())
            to_world = cache.GetLocalToWorldTransform(prim)
            ids = list(ids or [])
            for k, target in enumerate(targets):
                proto = stage.GetPrimAtPath(target)
                if not proto:
                    warnings.append(f"prim {prim.GetPath()}: prototype {target} does not exist")
                    continue
                # Prototype k's instances: instance transform, then the instancer's.
                mats = [matrix(Gf.Matrix4d(xforms[i]) * to_world) for i in range(min(len(ids), len(xforms))) if ids[i] == k]
                if not mats:
                    continue
                # The instance transforms include the prototype root's own
                # transform; its ancestors' do not count.
                inv_root = cache.GetLocalToWorldTransform(proto).GetInverse()
                for p in Usd.PrimRange(proto, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
                    if p.IsA(UsdGeom.BasisCurves) and drawn(p):
                        rel = cache.GetLocalToWorldTransform(p) * inv_root
                        sets.append(curve_set(p, rel, {"instancer": str(prim.GetPath()),
                                                        "data": blob(np.array(mats), "<f8", 16)}))
                    elif p.IsA(UsdGeom.PointInstancer) and p != proto:
                        warnings.append(f"prim {p.GetPath()}: a point instancer inside a prototype is not read")
            it.PruneChildren()
            continue
        if prim.IsA(UsdGeom.BasisCurves):
            if drawn(prim):
                sets.append(curve_set(prim, cache.GetLocalToWorldTransform(prim)))
            continue
        if prim.GetTypeName():
            seen_types.add(str(prim.GetTypeName()))
    if not sets:
        where = f"prim {want}" if want else "the file"
        kinds = f" (it holds {', '.join(sorted(seen_types))})" if seen_types else ""
        fail(3, f"{where}: no BasisCurves to render{kinds}")

    header = json.dumps({"version": 1, "sets": sets, "warnings": warnings}).encode()
    out = sys.stdout.buffer
    out.write(b"PELTUSD1")
    out.write(struct.pack("<Q", len(header)))
    out.write(header)
    for b in blobs:
        out.write(b)
    out.flush()


main()
