# Render a felt .glb (and its .vdb shadow grid) in Blender.
#
#   blender -b --python-exit-code 1 --python scripts/blender_felt.py -- IN.glb IN.vdb|- OUT.png [--samples N] [--size PX]
#           [--volume-scale X]   (X times felt's own extinction, default 1: a faint haze; 5-10 shows it plainly)
#
# Tried with Debian 12's Blender 3.4.1 (apt-get install blender). Its glTF importer lacks the Draco library
# and does not read EXT_meshopt_compression, so IN.glb must be `felt --compress none` output (lines or
# ribbons). What the script does, and why:
#   - imports the .glb; the importer turns glTF +Y up into Blender +Z up.
#   - LINES arrive as loose edges, which neither Cycles nor Eevee renders, and without their colours (the
#     importer stores COLOR_0 per face corner; an edge has none). The script reads COLOR_0 back from the
#     .glb itself, stores it per vertex, and a Geometry Nodes modifier turns each edge chain into a thin
#     tube (Mesh to Curve -> Curve to Mesh with a 3-sided circle profile, radius half a segment length:
#     a strand one output pixel wide). Ribbons are triangles and render as imported.
#   - the strands are unlit (KHR_materials_unlit, lighting baked into COLOR_0): emission of the vertex
#     colour, mixed with transparency by the strand opacity (COLOR_0 alpha).
#   - imports the .vdb as a volume object. The VDB importer does not convert axes, and felt's VDB is in
#     the glTF frame (+Y up), so the volume is rotated +90 degrees about X to overlay the fibers. The
#     'density' grid times its density_scale and extinction_f metadata (read with vdb_print) is the
#     extinction felt's own shadow pass used.
#   - checks the volume lines up: rendered alone from the front, its silhouette's box and the fibers'
#     overlap (IoU >= 0.6); then renders the still with Cycles on the CPU and checks it is not blank
#     (exit 1 with one line otherwise).
import json
import math
import os
import struct
import sys

import bpy
import numpy as np
from mathutils import Vector

# Debian 12 pairs Blender 3.4's glTF importer with numpy 1.24, which removed the np.bool alias the
# importer still uses (set_poly_smoothing): put the alias back before importing.
if "bool" not in np.__dict__:
    np.bool = bool


def fail(msg):
    print("blender_felt: FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    opts = {"samples": 16, "size": 480, "volume-scale": 1.0}
    pos = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--samples", "--size", "--volume-scale") and i + 1 < len(argv):
            opts[a[2:]] = (float if a == "--volume-scale" else int)(argv[i + 1])
            i += 2
            continue
        pos.append(a)
        i += 1
    if len(pos) != 3:
        fail("usage: blender -b --python-exit-code 1 --python blender_felt.py -- IN.glb IN.vdb|- OUT.png [--samples N] [--size PX] [--volume-scale X]")
    return pos[0], (None if pos[1] == "-" else pos[1]), pos[2], opts


# --- the .glb, read directly (only for what the importer drops: COLOR_0 on line primitives) -------------

COMPONENT = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_glb(path):
    with open(path, "rb") as f:
        data = f.read()
    magic, _version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF":
        fail(path + " is not a binary glTF (.glb) file")
    off, doc, binary = 12, None, b""
    while off + 8 <= length:
        clen, ctype = struct.unpack_from("<II", data, off)
        chunk = data[off + 8: off + 8 + clen]
        if ctype == 0x4E4F534A:
            doc = json.loads(chunk)
        elif ctype == 0x004E4942:
            binary = chunk
        off += 8 + clen
    if doc is None:
        fail(path + " has no JSON chunk")
    return doc, binary


def read_accessor(doc, binary, index):
    acc = doc["accessors"][index]
    if "bufferView" not in acc:
        fail("accessor %d has no bufferView (compressed data): export with --compress none" % index)
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(COMPONENT[acc["componentType"]])
    width = WIDTH[acc["type"]]
    stride = view.get("byteStride", dtype.itemsize * width)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    raw = np.frombuffer(binary, dtype=np.uint8, count=stride * (acc["count"] - 1) + dtype.itemsize * width, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(acc["count"], dtype.itemsize * width), strides=(stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(acc["count"], width)
    if acc.get("normalized"):
        out = out.astype(np.float32) / float(np.iinfo(dtype).max)
    return out


# --- scene building ---------------------------------------------------------------------------------------

def fiber_material(name="felt strands"):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    mat.blend_method = "BLEND"      # Eevee; Cycles follows the shader
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "felt_color"
    emit = nt.nodes.new("ShaderNodeEmission")
    clear = nt.nodes.new("ShaderNodeBsdfTransparent")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(attr.outputs["Color"], emit.inputs["Color"])
    nt.links.new(attr.outputs["Alpha"], mix.inputs["Fac"])   # alpha 0: clear, 1: the baked colour
    nt.links.new(clear.outputs[0], mix.inputs[1])
    nt.links.new(emit.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


def tube_modifier(obj, radius, mat):
    ng = bpy.data.node_groups.new("felt strands to tubes", "GeometryNodeTree")
    ng.inputs.new("NodeSocketGeometry", "Geometry")
    ng.outputs.new("NodeSocketGeometry", "Geometry")
    n = ng.nodes
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    m2c = n.new("GeometryNodeMeshToCurve")
    circle = n.new("GeometryNodeCurvePrimitiveCircle")
    circle.inputs["Resolution"].default_value = 3
    circle.inputs["Radius"].default_value = radius
    c2m = n.new("GeometryNodeCurveToMesh")
    setmat = n.new("GeometryNodeSetMaterial")
    setmat.inputs["Material"].default_value = mat
    ng.links.new(gin.outputs[0], m2c.inputs["Mesh"])
    ng.links.new(m2c.outputs["Curve"], c2m.inputs["Curve"])
    ng.links.new(circle.outputs["Curve"], c2m.inputs["Profile Curve"])
    ng.links.new(c2m.outputs["Mesh"], setmat.inputs["Geometry"])
    ng.links.new(setmat.outputs["Geometry"], gout.inputs[0])
    mod = obj.modifiers.new("felt tubes", "NODES")
    mod.node_group = ng


def import_fibers(glb_path):
    doc, binary = read_glb(glb_path)
    for ext in doc.get("extensionsRequired", []):
        if ext in ("KHR_draco_mesh_compression", "EXT_meshopt_compression"):
            fail("%s needs %s, which Blender 3.x cannot import here; export with felt --compress none" % (glb_path, ext))
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=glb_path)
    imported = [o for o in bpy.data.objects if o not in before]
    by_name = {o.name: o for o in imported if o.type == "MESH"}
    mat = fiber_material()
    fibers = []
    for node in doc.get("nodes", []):
        if "mesh" not in node:
            continue
        obj = by_name.get(node.get("name", ""))
        if obj is None:
            fail("imported scene has no object named '%s'" % node.get("name", ""))
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        if "COLOR_0" not in prim["attributes"]:
            fail("layer '%s' has no COLOR_0" % obj.name)
        col = read_accessor(doc, binary, prim["attributes"]["COLOR_0"])
        if col.shape[1] == 3:
            col = np.hstack([col, np.ones((len(col), 1), np.float32)])
        idx = read_accessor(doc, binary, prim["indices"]).ravel() if "indices" in prim else np.arange(len(col))
        # The importer keeps the used vertices in ascending index order (np.unique), so Blender vertex k is
        # glTF vertex unique[k].
        used = np.unique(idx)
        mesh = obj.data
        if len(mesh.vertices) != len(used):
            fail("layer '%s': %d vertices imported, %d expected" % (obj.name, len(mesh.vertices), len(used)))
        attr = mesh.color_attributes.new("felt_color", "FLOAT_COLOR", "POINT")
        attr.data.foreach_set("color", col[used].astype(np.float32).ravel())
        mesh.materials.clear()
        mesh.materials.append(mat)
        if prim.get("mode", 4) == 1:
            # Half a segment length: segments are one output pixel long (felt --segment-length 1).
            co = np.empty(len(mesh.vertices) * 3, np.float32)
            mesh.vertices.foreach_get("co", co)
            ev = np.empty(len(mesh.edges) * 2, np.int64)
            mesh.edges.foreach_get("vertices", ev)
            co = co.reshape(-1, 3)
            ev = ev.reshape(-1, 2)
            lengths = np.linalg.norm(co[ev[:, 0]] - co[ev[:, 1]], axis=1)
            radius = 0.5 * float(np.median(lengths[lengths > 0])) if np.any(lengths > 0) else 1e-4
            tube_modifier(obj, radius, mat)
        fibers.append(obj)
    if not fibers:
        fail(glb_path + " holds no meshes")
    return fibers, doc


def world_bounds(objs):
    dg = bpy.context.evaluated_depsgraph_get()
    lo, hi = Vector((1e30,) * 3), Vector((-1e30,) * 3)
    for o in objs:
        e = o.evaluated_get(dg)
        for c in e.bound_box:
            w = e.matrix_world @ Vector(c)
            lo = Vector(map(min, lo, w))
            hi = Vector(map(max, hi, w))
    return lo, hi


def vdb_metadata(vdb_path, grid):
    """name -> value text of one grid's metadata, from `vdb_print -m` (libopenvdb-tools); {} without it."""
    import subprocess
    try:
        text = subprocess.run(["vdb_print", "-m", vdb_path], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return {}
    meta, current = {}, None
    for line in text.splitlines():
        if line and not line[0].isspace():
            current = line.split()[0]
        elif current == grid and ":" in line:
            k, v = line.strip().split(":", 1)
            meta[k.strip()] = v.strip()
    return meta


def import_volume(vdb_path, glb_path, volume_scale):
    before = set(bpy.data.objects)
    bpy.ops.object.volume_import(filepath=vdb_path, align="WORLD", location=(0, 0, 0))
    vol = [o for o in bpy.data.objects if o not in before and o.type == "VOLUME"]
    if not vol:
        fail("no volume object imported from " + vdb_path)
    vol = vol[0]
    vol.rotation_euler = (math.radians(90.0), 0.0, 0.0)   # glTF/felt +Y up -> Blender +Z up
    grids = vol.data.grids
    grids.load()
    names = [g.name for g in grids]
    if "density" not in names:
        fail("%s has no 'density' grid (grids: %s)" % (vdb_path, ", ".join(names) or "none"))
    # Extinction (1/m) = stored density * density_scale (its maximum: a fog volume holds 0..1) *
    # extinction_f (f of Eq. 1, metres): the attenuation felt's own shadow pass used. Blender 3.4 does not
    # expose grid metadata to Python, so it is read with vdb_print.
    meta = vdb_metadata(vdb_path, "density")
    try:
        scale = float(meta["density_scale"]) * float(meta["extinction_f"])
    except (KeyError, ValueError):
        scale = 100.0
        print("blender_felt: note: no density_scale/extinction_f metadata (is vdb_print installed?); "
              "using extinction 100/m per unit density")
    mat = bpy.data.materials.new("felt shadow grid")
    mat.use_nodes = True
    pv = mat.node_tree.nodes.get("Principled Volume")
    if pv is None:
        pv = mat.node_tree.nodes.new("ShaderNodeVolumePrincipled")
        mat.node_tree.links.new(pv.outputs[0], mat.node_tree.nodes["Material Output"].inputs["Volume"])
    pv.inputs["Color"].default_value = (0.55, 0.7, 1.0, 1.0)
    pv.inputs["Density"].default_value = scale * volume_scale
    pv.inputs["Density Attribute"].default_value = "density"
    vol.data.materials.append(mat)
    return vol


def setup_render(out_png, size, samples, fibers_lo, fibers_hi):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    # 12 layers of 10%-opaque strands: every strand crossed is one transparent bounce.
    scene.cycles.transparent_max_bounces = 128
    scene.cycles.max_bounces = 128
    scene.cycles.volume_step_rate = 1.0
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = out_png
    scene.view_settings.view_transform = "Standard"   # baked colours as they are, like the web viewer

    world = bpy.data.worlds.new("felt background")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.01, 0.01, 0.01, 1.0)
    scene.world = world

    # felt's default light (-0.5, 0.6, 0.6) toward the light, glTF frame -> Blender (x, -z, y).
    sun = bpy.data.objects.new("felt light", bpy.data.lights.new("felt light", "SUN"))
    sun.data.energy = 3.0
    toward = Vector((-0.5, -0.6, 0.6)).normalized()
    sun.rotation_euler = toward.to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(sun)

    # A slightly raised three-quarter view, so the felt's thickness (and the volume's) shows.
    centre = (fibers_lo + fibers_hi) / 2
    extent = max((fibers_hi - fibers_lo).length, 1e-3)
    cam = bpy.data.objects.new("felt camera", bpy.data.cameras.new("felt camera"))
    cam.data.lens = 50
    d = extent * 1.45
    az, el = math.radians(25.0), math.radians(20.0)
    cam.location = centre + Vector((d * math.sin(az) * math.cos(el), -d * math.cos(az) * math.cos(el), d * math.sin(el)))
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    cam.data.clip_start = extent / 1000
    cam.data.clip_end = extent * 100
    scene.collection.objects.link(cam)
    scene.camera = cam


def silhouette(show, every, lo, hi, res=96):
    """Bounding box (x0, y0, x1, y1, in 0..1 of the frame) of what `show` covers, rendered alone from the
    front (Blender -Y, glTF +Z) with an orthographic camera framing the fibers."""
    scene = bpy.context.scene
    saved = (scene.camera, scene.render.resolution_x, scene.render.resolution_y, scene.cycles.samples,
             scene.render.filepath)
    for o in every:
        o.hide_render = o not in show
    centre = (lo + hi) / 2
    cam = bpy.data.objects.new("felt front", bpy.data.cameras.new("felt front"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 1.2 * max(hi.x - lo.x, hi.z - lo.z)
    cam.location = centre + Vector((0.0, -(hi - lo).length * 2, 0.0))
    cam.rotation_euler = (math.radians(90.0), 0.0, 0.0)   # looks along +Y, Z up
    cam.data.clip_end = (hi - lo).length * 10
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.cycles.samples = 4
    path = os.path.join(bpy.app.tempdir or "/tmp", "felt_silhouette_%d.png" % os.getpid())
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.empty(res * res * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    os.remove(path)
    px = px.reshape(res, res, 4)[:, :, :3]
    mask = np.abs(px - px[0, 0]).max(axis=2) > 3.0 / 255.0
    for o in every:
        o.hide_render = False
    bpy.data.objects.remove(cam)
    scene.camera, scene.render.resolution_x, scene.render.resolution_y, scene.cycles.samples, scene.render.filepath = saved
    if not mask.any():
        fail("nothing visible in the front silhouette of " + ", ".join(o.name for o in show[:2]))
    ys, xs = np.nonzero(mask)
    return (xs.min() / res, ys.min() / res, (xs.max() + 1) / res, (ys.max() + 1) / res)


def box_iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    area = lambda r: (r[2] - r[0]) * (r[3] - r[1])
    return inter / (area(a) + area(b) - inter)


def check_picture(out_png):
    img = bpy.data.images.load(out_png)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(-1, 4)[:, :3]
    bg = px[0]   # a corner: background
    lit = np.count_nonzero(np.abs(px - bg).max(axis=1) > 4.0 / 255.0)
    return lit / float(w * h)


def main():
    glb, vdb, out_png, opts = parse_args()
    out_png = os.path.abspath(out_png)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibers, _doc = import_fibers(os.path.abspath(glb))
    lo, hi = world_bounds(fibers)
    print("blender_felt: %d layers, fiber bounds %s .. %s" % (len(fibers), tuple(round(v, 4) for v in lo), tuple(round(v, 4) for v in hi)))
    if vdb:
        vol = import_volume(os.path.abspath(vdb), os.path.abspath(glb), opts["volume-scale"])
        vlo, vhi = world_bounds([vol])
        print("blender_felt: volume bounds %s .. %s" % (tuple(round(v, 4) for v in vlo), tuple(round(v, 4) for v in vhi)))
    setup_render(out_png, opts["size"], opts["samples"], lo, hi)
    if vdb:
        # Lined up: seen from the front, the volume alone and the fibers alone cover the same region.
        # (The grid is light-aligned, so its bounding box says little; the rendered silhouettes do.)
        f_box = silhouette(fibers, fibers + [vol], lo, hi)
        v_box = silhouette([vol], fibers + [vol], lo, hi)
        iou = box_iou(f_box, v_box)
        print("blender_felt: front silhouettes: fibers %s, volume %s, IoU %.2f" % (
            tuple(round(v, 3) for v in f_box), tuple(round(v, 3) for v in v_box), iou))
        if iou < 0.6:
            fail("volume does not line up with the fibers: front silhouettes overlap by IoU %.2f (fibers %s, volume %s)"
                 % (iou, tuple(round(v, 3) for v in f_box), tuple(round(v, 3) for v in v_box)))
    setup_render(out_png, opts["size"], opts["samples"], lo, hi)
    bpy.ops.render.render(write_still=True)
    if not os.path.exists(out_png):
        fail("render wrote no " + out_png)
    frac = check_picture(out_png)
    if frac < 0.05:
        fail("%s is nearly blank: %.2f%% of pixels differ from the background" % (out_png, 100 * frac))
    print("blender_felt: ok %s (%s %s, %.1f%% of pixels lit)" % (out_png, bpy.app.version_string,
          "with volume" if vdb else "no volume", 100 * frac))


main()
