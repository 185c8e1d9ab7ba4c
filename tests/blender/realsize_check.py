# scripts/blender_felt.py on a real-size felt .glb (a layer in several primitives), judged against felt's
# own report, the file and felt's preview:
#
#   blender -b --factory-startup --python-exit-code 1 --python tests/blender/realsize_check.py -- GLB OUT.png
#           [--samples N] [--size PX] [--blocks G] [--engine cycles|eevee]
#
# Runs the script's main() (GLB, no .vdb, --felt-view: felt's preview's view), then checks, with the scene
# it left:
#   - vertices: the layers' imported vertices are the report's glb.vertices (a sculpture's core,
#     glb.core.vertices), and each layer's strands (a Curves object) hold every one of its vertices;
#   - colours: on a sample of every layer's vertices, Blender's position is the file's POSITION and the
#     script's felt_color the file's COLOR_0 at the glTF vertex the importer made it from (primitive by
#     primitive, np.unique of its indices: the file read here by a reader of this file's own, not the
#     script's);
#   - the render: not blank (the script's own check), and its block means correlate per channel with felt's
#     preview (<stem>.png), r >= 0.9 on GxG blocks.
# Prints the import and render times. Exit 0 passed, 1 one FAIL line.
import json
import os
import struct
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import blender_felt  # noqa: E402  (installs the np.bool alias Blender 3.4's importer needs on numpy 1.24)
import bpy  # noqa: E402

label = "?"


def fail(msg):
    print("realsize_check: FAIL %s: %s" % (label, msg), file=sys.stderr)
    sys.exit(1)


def glb_arrays(path):
    """(json, accessor(index) -> float64 array of rows): a GLB's accessors, normalized integers to 0..1."""
    data = open(path, "rb").read()
    jlen = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jlen])
    bin_off = 20 + jlen + 8
    comps = {5121: "u1", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
    widths = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        dt = np.dtype(comps[a["componentType"]])
        n, w = a["count"], widths[a["type"]]
        stride = v.get("byteStride", dt.itemsize * w)
        start = bin_off + v.get("byteOffset", 0) + a.get("byteOffset", 0)
        rows = np.ndarray((n, w), dt, data, start, (stride, dt.itemsize)).astype(np.float64)
        return rows / np.iinfo(dt).max if a.get("normalized") else rows
    return doc, accessor


def blocks(path, g):
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    px = px.reshape(h, w, 4)[:, :, :3].astype(np.float64)
    ys, xs = np.arange(h) * g // h, np.arange(w) * g // w
    out = np.zeros((g, g, 3))
    n = np.zeros((g, g, 1))
    np.add.at(out, (ys[:, None], xs[None, :]), px)
    np.add.at(n, (ys[:, None], xs[None, :]), 1)
    return out / n, (w, h)


def main():
    global label
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    opts = {"samples": "8", "size": "512", "blocks": "64", "engine": "cycles"}
    pos = []
    i = 0
    while i < len(argv):
        if argv[i] in ("--samples", "--size", "--blocks", "--engine") and i + 1 < len(argv):
            opts[argv[i][2:]] = argv[i + 1]
            i += 2
            continue
        pos.append(argv[i])
        i += 1
    if len(pos) != 2:
        fail("usage: blender -b --python realsize_check.py -- GLB OUT.png [--samples N] [--size PX] [--blocks G] [--engine E]")
    glb, out_png = (os.path.abspath(p) for p in pos)
    label = os.path.basename(glb)
    stem = os.path.splitext(glb)[0]
    report = json.load(open(stem + ".json"))

    made = blender_felt.main([glb, "-", out_png, "--felt-view", "--samples", opts["samples"], "--size", opts["size"],
                             "--engine", opts["engine"]])
    doc, accessor = glb_arrays(glb)

    # Vertices.
    layers = made["layers"]
    got = sum(len(o.data.vertices) for o, _ in layers)
    prims = sum(len(c) for _, c in layers)
    if got != report["glb"]["vertices"]:
        fail("the layers imported %d vertices, the report's glb.vertices is %d" % (got, report["glb"]["vertices"]))
    if prims != report["glb"]["primitives"]:
        fail("%d layer primitives read, the report's glb.primitives is %d" % (prims, report["glb"]["primitives"]))
    if prims <= len(layers):
        fail("every layer is one primitive (%d layers): not a real-size case" % len(layers))
    core = report["glb"].get("core")
    if core:
        cv = sum(len(o.data.vertices) for o in made["others"])
        if cv != core["vertices"]:
            fail("the core imported %d vertices, the report's glb.core.vertices is %d" % (cv, core["vertices"]))
    dg = bpy.context.evaluated_depsgraph_get()
    for (o, _), f in zip(layers, made["fibers"]):
        if f.type == "CURVES":
            points = len(f.evaluated_get(dg).data.points)
            if points != len(o.data.vertices):
                fail("'%s': its strands hold %d curve points, the layer %d vertices" % (f.name, points, len(o.data.vertices)))

    # Colours (and positions) on a sample of each layer's vertices, traced to the file's primitives.
    by_name = {n["name"]: n for n in doc["nodes"] if "mesh" in n}
    rng = np.random.default_rng(1)
    checked = 0
    worst_c = worst_p = 0.0
    for o, _ in layers:
        mesh = o.data
        n = len(mesh.vertices)
        co = np.empty(n * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        m = np.array(o.matrix_world, np.float64)
        co = co.reshape(n, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        col = np.empty(n * 4, np.float32)
        mesh.color_attributes["felt_color"].data.foreach_get("color", col)
        col = col.reshape(n, 4)
        want_p, want_c = [], []
        for prim in doc["meshes"][by_name[o.name]["mesh"]]["primitives"]:
            used = np.unique(accessor(prim["indices"]).ravel().astype(np.int64))
            want_p.append(accessor(prim["attributes"]["POSITION"])[used])
            c = accessor(prim["attributes"]["COLOR_0"])[used]
            want_c.append(c if c.shape[1] == 4 else np.hstack([c, np.ones((len(c), 1))]))
        want_p, want_c = np.vstack(want_p), np.vstack(want_c)
        pick = rng.choice(n, size=min(n, 500), replace=False)
        # glTF +Y up -> Blender +Z up: (x, y, z) -> (x, -z, y).
        gp = want_p[pick][:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
        dp = float(np.abs(co[pick] - gp).max())
        dc = float(np.abs(col[pick] - want_c[pick]).max())
        worst_p, worst_c = max(worst_p, dp), max(worst_c, dc)
        if dp > 1e-6 or dc > 1e-6:
            fail("'%s': on %d sampled vertices Blender's positions differ from the file's by up to %.3g m and "
                 "felt_color from COLOR_0 by up to %.3g" % (o.name, len(pick), dp, dc))
        checked += len(pick)

    # The render against felt's preview, same view.
    preview = next((f["path"] for f in report["files"] if f["kind"] == "preview"), None)
    if not preview:
        fail("the report lists no preview")
    preview = os.path.join(os.path.dirname(glb), os.path.basename(preview))
    g = int(opts["blocks"])
    a, asize = blocks(preview, g)
    b, bsize = blocks(out_png, g)
    if abs(asize[0] / asize[1] - bsize[0] / bsize[1]) > 0.01:
        fail("render %dx%d, preview %dx%d: not the same aspect" % (bsize + asize))
    r = [float(np.corrcoef(a[:, :, k].ravel(), b[:, :, k].ravel())[0, 1]) for k in range(3)]
    dm = [255 * float(b[:, :, k].mean() - a[:, :, k].mean()) for k in range(3)]
    print("realsize_check: %s: %d layers, %d primitives, %d vertices (report %d)%s; %d sampled vertices: positions "
          "within %.2g m, colours within %.2g of COLOR_0; render from felt's view against the preview on %dx%d blocks: r %s, "
          "mean difference %s of 255; import %.1f s, render %.1f s (%s, %dx%d, %s samples)" % (
              label, len(layers), prims, got, report["glb"]["vertices"],
              ", core %d vertices" % core["vertices"] if core else "", checked, worst_p, worst_c, g, g,
              ",".join("%.4f" % x for x in r), ",".join("%+.1f" % x for x in dm), made["import_s"], made["render_s"],
              opts["engine"], bsize[0], bsize[1], opts["samples"]))
    for k in range(3):
        if not r[k] >= 0.9:
            fail("the render correlates %.4f with felt's preview in channel %s (need >= 0.9)" % (r[k], "rgb"[k]))
    print("realsize_check: ok " + label)


main()
