# Render a felt .glb (and its .vdb shadow grid) in Blender.
#
#   blender -b --python-exit-code 1 --python scripts/blender_felt.py -- IN.glb IN.vdb|- OUT.png [--samples N] [--size PX]
#           [--volume-scale X]   (X times felt's own extinction, default 1: a faint haze; 5-10 shows it plainly)
#           [--felt-view]        (felt's preview's view, from IN's report <stem>.json, instead of a three-quarter one)
#           [--engine cycles|eevee]
#
# Tried with Debian 12's Blender 3.4.1 (apt-get install blender python3-numpy). Its glTF importer lacks the
# Draco library and does not read EXT_meshopt_compression, so IN.glb must be `felt --compress none` output
# (lines or ribbons). What the script does, and why:
#   - puts back numpy's np.bool alias, which the importer uses and Debian's numpy 1.24 removed (below).
#   - imports the .glb; the importer turns glTF +Y up into Blender +Z up, and makes one object per felt
#     layer, its primitives (a real-size layer is cut into chunks of at most 2^17 vertices) joined.
#   - LINES arrive as loose edges, which neither Cycles nor Eevee renders, and without their colours (the
#     importer stores COLOR_0 per face corner; an edge has none). The script reads COLOR_0 back from the
#     .glb itself, primitive by primitive, stores it per vertex, and a Curves object (hair curves) per
#     layer draws its edge chains as strands one segment (one output pixel) wide, through a Geometry Nodes
#     modifier (Mesh to Curve, Set Curve Radius). Ribbons are triangles and render as imported. Other
#     objects (a sculpture's core, an image's base quad) keep the importer's own material (its texture times
#     COLOR_0, unlit; the base quad alpha-clipped).
#   - the strands are unlit (KHR_materials_unlit, lighting baked into COLOR_0): emission of the vertex
#     colour, mixed with transparency by the strand opacity (COLOR_0 alpha).
#   - imports the .vdb as a volume object. The VDB importer does not convert axes, and felt's VDB is in
#     the glTF frame (+Y up), so the volume is rotated +90 degrees about X to overlay the fibers. The
#     'density' grid times its density_scale and extinction_f metadata (read with vdb_print) is the
#     extinction felt's own shadow pass used.
#   - checks the volume lines up: rendered alone from the front, its silhouette's box and the fibers'
#     overlap (IoU >= 0.6); then renders the still (Cycles on the CPU by default) and checks it is not
#     blank (exit 1 with one line otherwise). It prints the import and render times.
import json
import math
import os
import struct
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Vector

# Debian 12 pairs Blender 3.4's glTF importer with numpy 1.24, which removed the np.bool alias the
# importer still uses (set_poly_smoothing): put the alias back before importing.
if "bool" not in np.__dict__:
    np.bool = bool


def fail(msg):
    print("blender_felt: FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


USAGE = ("usage: blender -b --python-exit-code 1 --python blender_felt.py -- IN.glb IN.vdb|- OUT.png [--samples N] "
         "[--size PX] [--volume-scale X] [--felt-view] [--engine cycles|eevee]")


def parse_args(argv):
    opts = {"samples": 16, "size": 480, "volume-scale": 1.0, "felt-view": False, "engine": "cycles"}
    pos = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--samples", "--size", "--volume-scale") and i + 1 < len(argv):
            opts[a[2:]] = (float if a == "--volume-scale" else int)(argv[i + 1])
            i += 2
            continue
        if a == "--engine" and i + 1 < len(argv):
            if argv[i + 1] not in ("cycles", "eevee"):
                fail("--engine: expected cycles or eevee, got '%s'" % argv[i + 1])
            opts["engine"] = argv[i + 1]
            i += 2
            continue
        if a == "--felt-view":
            opts["felt-view"] = True
        elif a.startswith("--"):
            fail("unknown option %s; %s" % (a, USAGE))
        else:
            pos.append(a)
        i += 1
    if len(pos) != 3:
        fail(USAGE)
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


def strand_curves(mesh_obj, radius, mat):
    """A Curves object (Blender's hair curves) drawing mesh_obj's edge chains as strands of `radius`: a
    Geometry Nodes modifier reads the mesh (Object Info, in world space), turns each chain into a curve
    (Mesh to Curve keeps the point attributes, felt_color among them) and sets the radius and material.
    Cycles renders hair curves as curve primitives: 8.7 M strand vertices (a 256 px photo) stay 8.7 M
    curve points, where tubes (Curve to Mesh, 3-sided, as this script made before) would be 6 triangles a
    segment, 47 M. The mesh itself is hidden from renders: its loose edges do not render anyway."""
    ng = bpy.data.node_groups.new("felt edges to strands", "GeometryNodeTree")
    ng.inputs.new("NodeSocketGeometry", "Geometry")
    ng.outputs.new("NodeSocketGeometry", "Geometry")
    n = ng.nodes
    gout = n.new("NodeGroupOutput")
    n.new("NodeGroupInput")
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = "RELATIVE"
    info.inputs["Object"].default_value = mesh_obj
    m2c = n.new("GeometryNodeMeshToCurve")
    rad = n.new("GeometryNodeSetCurveRadius")
    rad.inputs["Radius"].default_value = radius
    setmat = n.new("GeometryNodeSetMaterial")
    setmat.inputs["Material"].default_value = mat
    ng.links.new(info.outputs["Geometry"], m2c.inputs["Mesh"])
    ng.links.new(m2c.outputs["Curve"], rad.inputs["Curve"])
    ng.links.new(rad.outputs["Curve"], setmat.inputs["Geometry"])
    ng.links.new(setmat.outputs["Geometry"], gout.inputs[0])
    curves = bpy.data.hair_curves.new(mesh_obj.name + " strands")
    curves.materials.append(mat)
    obj = bpy.data.objects.new(mesh_obj.name + " strands", curves)
    for c in mesh_obj.users_collection:
        c.objects.link(obj)
    obj.modifiers.new("felt strands", "NODES").node_group = ng
    mesh_obj.hide_render = True
    return obj


def layer_colours(doc, binary, mesh_index, name):
    """COLOR_0 as RGBA, one row per vertex the importer makes of glTF mesh mesh_index, in its order: the
    importer appends each primitive's used vertices (np.unique of its indices, ascending) after the
    previous primitives', so a layer cut into several primitives (felt's chunks of at most
    ExportSettings::chunkVertices vertices) is one object whose vertices run primitive by primitive.
    Also each primitive's count of used vertices, its draw modes."""
    colours, counts, modes = [], [], set()
    for p, prim in enumerate(doc["meshes"][mesh_index]["primitives"]):
        if "COLOR_0" not in prim["attributes"]:
            fail("layer '%s' primitive %d has no COLOR_0" % (name, p))
        col = read_accessor(doc, binary, prim["attributes"]["COLOR_0"])
        if col.shape[1] == 3:
            col = np.hstack([col, np.ones((len(col), 1), np.float32)])
        idx = read_accessor(doc, binary, prim["indices"]).ravel() if "indices" in prim else np.arange(len(col))
        used = np.unique(idx)
        colours.append(col[used].astype(np.float32))
        counts.append(len(used))
        modes.add(prim.get("mode", 4))
    return np.vstack(colours), counts, modes


def import_fibers(glb_path):
    """Imports the .glb. Returns the objects that draw the strands (a Curves object per LINES layer, the
    imported mesh per ribbon layer), the layers' imported meshes with their per-primitive vertex counts,
    the other objects as imported (a sculpture's core, an image's base quad: the importer's own textured,
    unlit material), and the file's JSON."""
    doc, binary = read_glb(glb_path)
    for ext in doc.get("extensionsRequired", []):
        if ext in ("KHR_draco_mesh_compression", "EXT_meshopt_compression"):
            fail("%s needs %s, which Blender 3.x cannot import here; export with felt --compress none" % (glb_path, ext))
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=glb_path)
    imported = [o for o in bpy.data.objects if o not in before]
    by_name = {o.name: o for o in imported if o.type == "MESH"}
    mat = fiber_material()
    strands, layers, others = [], [], []
    for node in doc.get("nodes", []):
        if "mesh" not in node:
            continue
        obj = by_name.get(node.get("name", ""))
        if obj is None:
            fail("imported scene has no object named '%s'" % node.get("name", ""))
        if "layer" not in node.get("extras", {}):
            others.append(obj)   # not a felt layer (a sculpture's core, an image's base quad): as imported
            continue
        col, counts, modes = layer_colours(doc, binary, node["mesh"], obj.name)
        mesh = obj.data
        # The importer's vertex count is the sum of the primitives' used vertices; checked per primitive
        # in the message, so a mismatch says where it is.
        if len(mesh.vertices) != len(col):
            fail("layer '%s': %d vertices imported, %d expected (%d primitives: %s used vertices)" % (
                obj.name, len(mesh.vertices), len(col), len(counts), " + ".join(map(str, counts))))
        attr = mesh.color_attributes.new("felt_color", "FLOAT_COLOR", "POINT")
        attr.data.foreach_set("color", col.ravel())
        mesh.materials.clear()
        mesh.materials.append(mat)
        if len(mesh.polygons):
            mesh.polygons.foreach_set("material_index", np.zeros(len(mesh.polygons), np.int32))
        layers.append((obj, counts))
        if modes == {1}:
            # Half a segment length: segments are one output pixel long (felt --segment-length 1).
            co = np.empty(len(mesh.vertices) * 3, np.float32)
            mesh.vertices.foreach_get("co", co)
            ev = np.empty(len(mesh.edges) * 2, np.int64)
            mesh.edges.foreach_get("vertices", ev)
            co = co.reshape(-1, 3)
            ev = ev.reshape(-1, 2)
            lengths = np.linalg.norm(co[ev[:, 0]] - co[ev[:, 1]], axis=1)
            radius = 0.5 * float(np.median(lengths[lengths > 0])) if np.any(lengths > 0) else 1e-4
            strands.append(strand_curves(obj, radius, mat))
        elif 1 in modes:
            fail("layer '%s' mixes LINES with other draw modes" % obj.name)
        else:
            strands.append(obj)
    if not strands:
        fail(glb_path + " holds no felt layers")
    return strands, layers, others, doc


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


def setup_render(out_png, size, samples, fibers_lo, fibers_hi, engine="cycles"):
    scene = bpy.context.scene
    # Cycles on the CPU by default. Eevee also runs headless here (Blender -b makes an offscreen OpenGL
    # context; with no GPU, Mesa's software one), drawing hair curves as strips and the strands blended.
    scene.render.engine = "BLENDER_EEVEE" if engine == "eevee" else "CYCLES"
    scene.eevee.taa_render_samples = samples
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


def felt_view_camera(report, size):
    """felt's preview's own view: orthographic, from the report's view (azimuth about +Y, then elevation
    about +X, seen down -Z, in the glTF frame; (0, 0) for an image: the front) and fitted to its
    view_box as felt's preview fits it (the viewer's feltRender does the same), at the preview's aspect,
    the longer side `size` pixels. So the render can be laid over felt's preview pixel for pixel."""
    scene = bpy.context.scene
    ow, oh = report["output_size"]
    w, h = (size, max(1, round(size * oh / ow))) if ow >= oh else (max(1, round(size * ow / oh)), size)
    scene.render.resolution_x, scene.render.resolution_y = w, h
    az, el = (math.radians(v) for v in report.get("view", [0, 0]))
    lo, hi = (Vector(v) for v in report["view_box"])
    # The camera's rotation in the glTF frame (three.js Euler(-el, -az, 0, 'YXZ'): Ry(-az) Rx(-el)).
    q = Matrix.Rotation(-az, 3, "Y") @ Matrix.Rotation(-el, 3, "X")
    corners = [Vector((hi.x if c & 1 else lo.x, hi.y if c & 2 else lo.y, hi.z if c & 4 else lo.z)) for c in range(8)]
    local = [q.transposed() @ c for c in corners]
    lox, hix = min(p.x for p in local), max(p.x for p in local)
    loy, hiy = min(p.y for p in local), max(p.y for p in local)
    k = min(w / max(hix - lox, 1e-12), h / max(hiy - loy, 1e-12))   # pixels per metre
    extent = (hi - lo).length
    # Centred on the box's projection, 2 extents back along the view.
    eye = q @ Vector(((lox + hix) / 2, (loy + hiy) / 2, max(p.z for p in local) + 2 * extent))
    to_blender = Matrix.Rotation(math.radians(90.0), 3, "X")   # glTF (x, y, z) -> Blender (x, -z, y)
    cam = bpy.data.objects.new("felt view", bpy.data.cameras.new("felt view"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = max(w, h) / k
    cam.data.clip_start = extent / 1000
    cam.data.clip_end = extent * 10
    cam.matrix_world = Matrix.Translation(to_blender @ eye) @ (to_blender @ q).to_4x4()
    scene.collection.objects.link(cam)
    scene.camera = cam
    # felt's preview background (linear), behind the strands as in the preview.
    bg = [float(v) for v in str(report.get("settings", {}).get("background", "0,0,0,1")).split(",")][:3]
    if len(bg) == 3 and scene.world:
        scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (*bg, 1.0)
    return cam


def check_picture(out_png):
    img = bpy.data.images.load(out_png)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(-1, 4)[:, :3]
    bg = px[0]   # a corner: background
    lit = np.count_nonzero(np.abs(px - bg).max(axis=1) > 4.0 / 255.0)
    return lit / float(w * h)


def main(argv=None):
    """Runs the script; returns what it made (tests/blender/realsize_check.py inspects it)."""
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    glb, vdb, out_png, opts = parse_args(argv)
    out_png = os.path.abspath(out_png)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    t0 = time.monotonic()
    fibers, layers, others, doc = import_fibers(os.path.abspath(glb))
    lo, hi = world_bounds(fibers)
    t_import = time.monotonic() - t0
    vertices = sum(len(o.data.vertices) for o, _ in layers)
    print("blender_felt: %d layers (%d primitives, %d vertices)%s imported in %.1f s; fiber bounds %s .. %s" % (
        len(layers), sum(len(c) for _, c in layers), vertices, " and %d other objects" % len(others) if others else "",
        t_import, tuple(round(v, 4) for v in lo), tuple(round(v, 4) for v in hi)))
    vol = None
    if vdb:
        vol = import_volume(os.path.abspath(vdb), os.path.abspath(glb), opts["volume-scale"])
        vlo, vhi = world_bounds([vol])
        print("blender_felt: volume bounds %s .. %s" % (tuple(round(v, 4) for v in vlo), tuple(round(v, 4) for v in vhi)))
    setup_render(out_png, opts["size"], opts["samples"], lo, hi, opts["engine"])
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
    if opts["felt-view"]:
        report_path = os.path.splitext(os.path.abspath(glb))[0] + ".json"
        try:
            with open(report_path) as f:
                report = json.load(f)
        except (OSError, ValueError) as e:
            fail("--felt-view needs felt's report %s: %s" % (report_path, e))
        felt_view_camera(report, opts["size"])
    t0 = time.monotonic()
    bpy.ops.render.render(write_still=True)
    t_render = time.monotonic() - t0
    if not os.path.exists(out_png):
        fail("render wrote no " + out_png)
    frac = check_picture(out_png)
    if frac < 0.05:
        fail("%s is nearly blank: %.2f%% of pixels differ from the background" % (out_png, 100 * frac))
    scene = bpy.context.scene
    print("blender_felt: ok %s (%s %s, %s, %dx%d, %d samples, %s view, rendered in %.1f s, %.1f%% of pixels lit)" % (
        out_png, bpy.app.version_string, scene.render.engine, "with volume" if vdb else "no volume", scene.render.resolution_x,
        scene.render.resolution_y, opts["samples"], "felt's" if opts["felt-view"] else "three-quarter", t_render, 100 * frac))
    return {"fibers": fibers, "layers": layers, "others": others, "doc": doc, "volume": vol, "png": out_png,
            "import_s": t_import, "render_s": t_render}


if __name__ == "__main__":
    main()
