# What Blender's own glTF importer makes of a felt .glb, as a user meets it: no help from felt's scripts.
#
#   blender -b --factory-startup --python-exit-code 1 --python tests/blender/blender_facts.py -- GLB
#           [--report JSON] [--known-failure REGEX] [--no-line-colours]
#
# Prints one line of facts: imported or the importer's error (its last line), mesh objects, vertices,
# edges, faces, face corners, and the colour attributes the importer made with their min/max per channel.
# With no option the import must succeed and match felt's report (<stem>.json) and the file's contents
# (tests/js/glb_facts.mjs, run with node); colours are compared as Blender stores them, sRGB bytes
# (within one step).
# --known-failure REGEX: documents a failure measured in Debian 12's Blender 3.4.1 (docs/clients.md,
# output"): the import must fail with an error matching REGEX.
# --no-line-colours: documents that LINES import as loose edges with no colours: the import must succeed
# with the right counts and a colour attribute that holds no values (it lives on face corners, and edges
# have none). Either check fails if Blender stops failing that way, so a change is noticed.
# (scripts/blender_felt.py, which renders felt's output in Blender, works around the missing colours.)
# --geometry shells (the report's settings.geometry): a second line of facts, the objects bottom to top
# with their blend mode, sides, unlit or lit, texture size and imported extras.renderOrder; they, and each
# texture's pixels, are judged by tests/js/lib/shells.mjs --check (see check_shells).
import base64
import json
import os
import shutil
import subprocess
import sys

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SKIP = 77

# Debian 12 pairs Blender 3.4's glTF importer with numpy 1.24, which removed the np.bool alias the
# importer still uses: put it back, as scripts/blender_felt.py does.
if "bool" not in np.__dict__:
    np.bool = bool

label = "?"


def fail(msg):
    print("blender_facts: FAIL %s: %s" % (label, msg), file=sys.stderr)
    sys.exit(1)


def srgb_byte(linear):
    v = float(linear)
    s = v * 12.92 if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055
    return int(round(min(max(s, 0.0), 1.0) * 255))


def upstream(socket):
    """Every node feeding socket, through any number of links (the importer puts a Mix, "Multiply", between
    a texture and COLOR_0)."""
    seen, todo = [], [l.from_node for l in socket.links]
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.append(n)
        todo += [l.from_node for i in n.inputs for l in i.links]
    return seen


def unlit_texture(mat):
    """What the importer built for a material: (whether it is its KHR_materials_unlit tree, the image
    feeding the colour, the colour socket's own value, whether a colour attribute feeds it). Blender 3.4's
    importer writes unlit as an Emission mixed with a Transparent BSDF on "Is Camera Ray" (io_scene_gltf2/
    blender/imp/gltf2_blender_KHR_materials_unlit.py); the base colour texture feeds the Emission, times
    COLOR_0 (a Color Attribute node, through a Mix) where the primitive has one."""
    nodes = mat.node_tree.nodes if mat and mat.use_nodes else []
    emission = [n for n in nodes if n.bl_idname == "ShaderNodeEmission"]
    camera_ray = any(l.from_socket.name == "Is Camera Ray" for n in nodes if n.bl_idname == "ShaderNodeMixShader" for l in n.inputs["Fac"].links)
    lit = any(n.bl_idname.startswith("ShaderNodeBsdf") and n.bl_idname != "ShaderNodeBsdfTransparent" for n in nodes)
    # The colour: what feeds the Emission (unlit) or the Principled BSDF's Base Color (lit).
    sockets = [n.inputs["Color"] for n in emission] + [n.inputs["Base Color"] for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]
    feeding = [n for so in sockets for n in upstream(so)]
    image = next((n.image for n in feeding if n.bl_idname == "ShaderNodeTexImage"), None)
    vertex_colours = any(n.bl_idname in ("ShaderNodeVertexColor", "ShaderNodeAttribute") for n in feeding)
    colour = sockets[0].default_value[:3] if sockets else None
    return bool(emission) and camera_ray and not lit, image, colour, vertex_colours


def pixels(image):
    """An image's pixels as shells.mjs --check takes them: RGBA8, top row first, base64."""
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    # Blender's rows run bottom to top; its pixels of an 8-bit image are the bytes / 255.
    rgba = np.flipud(np.round(px.reshape(h, w, 4) * 255).astype(np.uint8))
    return {"width": w, "height": h, "rgba": base64.b64encode(rgba.tobytes()).decode()}


def world_vertices(o):
    """A mesh object's vertex positions and normals in world space (Blender's frame: glTF's +Y is its +Z)."""
    n = len(o.data.vertices)
    co, no = np.empty(n * 3, np.float32), np.empty(n * 3, np.float32)
    o.data.vertices.foreach_get("co", co)
    o.data.vertices.foreach_get("normal", no)
    m = np.array(o.matrix_world, np.float64)
    return co.reshape(n, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3], no.reshape(n, 3).astype(np.float64) @ m[:3, :3].T


def check_sculpture(objs):
    """A sculpture's shells, as check_shells sends them (shells.mjs checkSculpture judges them): the object
    "core" apart, its primitives the material slots its faces use (the importer makes one object of a
    mesh's primitives), its vertices only when that is one (it keeps each primitive's vertices apart), each
    material opaque or not, its image and whether COLOR_0 feeds it; each shell's box and, where it has the
    core's vertex count, how far each vertex moved from the core's and which way against Blender's own
    vertex normal there (the importer keeps a primitive's vertices in index order, so vertex i is the
    file's i in both; the file's NORMAL goes into custom split normals). Blender has no draw order
    for them: Eevee draws opaque objects before blended ones and sorts those by their origins' depth, and
    the shells share the model's origin (the note says which origins there are); the order sent is the
    core, then the shells by their boxes' size, innermost first, which the file's renderOrder must be."""
    core = next((o for o in objs if o.name == "core"), None)
    if core is None:
        fail("no object 'core' (a sculpture's shells lie over its core)")
    cpos, cnor = world_vertices(core)
    used = sorted({p.material_index for p in core.data.polygons})
    c = {"primitives": len(used), "triangles": sum(len(p.vertices) - 2 for p in core.data.polygons),
         "box": [cpos.min(0).tolist(), cpos.max(0).tolist()], "objects": []}
    if len(used) == 1:
        c["vertices"] = len(core.data.vertices)
    shown = []
    for i in used:
        mat = core.material_slots[i].material
        unlit, image, _, vc = unlit_texture(mat)
        entry = {"name": mat.name if mat else "", "blend": bool(mat) and mat.blend_method == "BLEND", "unlit": unlit, "vertexColors": vc,
                 "texture": None}
        if image:
            entry["texture"] = {"width": image.size[0], "height": image.size[1]}
            entry["image"] = pixels(image)
        c["objects"].append(entry)
        shown.append("core '%s' %s%s%s%s" % (entry["name"], mat.blend_method if mat else "no material", " unlit" if unlit else " lit",
                                          " times COLOR_0" if vc else "", " %dx%d %s" % (image.size[0], image.size[1], image.colorspace_settings.name) if image else ""))
    shells = []
    for o in objs:
        if o is core:
            continue
        mat = o.active_material
        unlit, image, _, _ = unlit_texture(mat)
        pos, _ = world_vertices(o)
        entry = {"name": o.name, "blend": bool(mat) and mat.blend_method == "BLEND", "doubleSided": bool(mat) and not mat.use_backface_culling,
                 "unlit": unlit, "texture": None, "box": [pos.min(0).tolist(), pos.max(0).tolist()]}
        if len(pos) == len(cpos):
            d = pos - cpos
            length = np.linalg.norm(d, axis=1)
            cos = np.einsum("ij,ij->i", d, cnor) / np.maximum(length * np.linalg.norm(cnor, axis=1), 1e-30)
            entry["offset"] = {"min": float(length.min()), "max": float(length.max()), "cosMin": float(cos.min())}
        if image:
            entry["texture"] = {"width": image.size[0], "height": image.size[1]}
            entry["image"] = pixels(image)
        shells.append((float(np.linalg.norm(pos.max(0) - pos.min(0))), o, entry))
    shells.sort(key=lambda e: e[0])
    for _, o, entry in shells:
        mat = o.active_material
        image = unlit_texture(mat)[1]
        shown.append("%s %s%s%s%s%s" % (o.name, mat.blend_method if mat else "no material", " double-sided" if entry["doubleSided"] else "",
                                         " unlit" if entry["unlit"] else " lit", " %dx%d %s" % (image.size[0], image.size[1], image.colorspace_settings.name) if image else "",
                                         " renderOrder %s" % o.get("renderOrder")))
    got = {"primitives": len(shells), "vertices": sum(len(o.data.vertices) for _, o, _ in shells),
           "indices": sum(3 * sum(len(p.vertices) - 2 for p in o.data.polygons) for _, o, _ in shells),
           "objects": [e for _, _, e in shells], "core": c, "order": ["core"] + [o.name for _, o, _ in shells]}
    origins = sorted({tuple(round(x, 9) for x in o.matrix_world.translation) for o in objs})
    return got, shown, "; origins %s" % ", ".join("(%s)" % ",".join("%g" % x for x in t) for t in origins)


def image_shells(objs):
    """An image's shells, as check_shells sends them: the objects in their heights' order."""
    got = {"primitives": len(objs), "vertices": sum(len(o.data.vertices) for o in objs),
           "indices": sum(3 * sum(len(p.vertices) - 2 for p in o.data.polygons) for o in objs), "objects": []}
    shown = []
    for o in sorted(objs, key=lambda o: -o.matrix_world.translation.y):
        mat = o.active_material
        unlit, image, colour, _ = unlit_texture(mat)
        entry = {"name": o.name, "blend": bool(mat) and mat.blend_method == "BLEND", "doubleSided": bool(mat) and not mat.use_backface_culling,
                 "unlit": unlit, "height": -o.matrix_world.translation.y, "texture": None}
        if image:
            entry["texture"] = {"width": image.size[0], "height": image.size[1]}
            entry["image"] = pixels(image)
        else:
            got["base"] = list(colour) if colour is not None else None
        got["objects"].append(entry)
        shown.append("%s %s%s%s%s%s" % (o.name, mat.blend_method if mat else "no material", " double-sided" if entry["doubleSided"] else "",
                                         " unlit" if unlit else " lit", " %dx%d %s" % (image.size[0], image.size[1], image.colorspace_settings.name) if image else "",
                                         " renderOrder %s" % o.get("renderOrder")))
    return got, shown


def check_shells(glb, report_path, report, objs):
    """--geometry shells: Blender's objects, materials and images, judged by tests/js/lib/shells.mjs --check
    (checkShells and checkShellPixels, as the other clients): counts, textures at the report's size,
    blend, double-sided, unlit, the heights, and each image's pixels the file's PNG decoded there, composited
    in Blender's order over its base into felt's preview. Blender has no draw order: Eevee sorts
    alpha-blended objects by their origins' distance to the view, so the order is the objects' heights
    along the felt's normal (glTF +Z is Blender's -Y), bottom to top, as seen from the front. A sculpture's
    shells and core: check_sculpture."""
    note = ""
    if report.get("kind") == "sculpture":
        got, shown, note = check_sculpture(objs)
    else:
        got, shown = image_shells(objs)
    run = subprocess.run(["node", os.path.join(ROOT, "tests/js/lib/shells.mjs"), glb, "--report", report_path, "--check"],
                         input=json.dumps(got), capture_output=True, text=True)
    out = run.stdout.strip() or run.stderr.strip()
    print("blender_facts: %s: shells, bottom to top: %s%s%s" % (label, "; ".join(shown), note, "" if run.returncode else "; " + out))
    if run.returncode != 0:
        fail(out[5:] if out.startswith("FAIL ") else "tests/js/lib/shells.mjs: " + out)
    print("blender_facts: ok " + label)


def main():
    global label
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    glb = report_path = known = None
    no_line_colours = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--report", "--known-failure") and i + 1 < len(argv):
            if a == "--report":
                report_path = argv[i + 1]
            else:
                known = argv[i + 1]
            i += 2
            continue
        if a == "--no-line-colours":
            no_line_colours = True
        elif a.startswith("--") or glb:
            fail("usage: blender -b --python blender_facts.py -- GLB [--report JSON] [--known-failure REGEX] [--no-line-colours]")
        else:
            glb = a
        i += 1
    if not glb:
        fail("usage: blender -b --python blender_facts.py -- GLB [...]")
    glb = os.path.abspath(glb)
    label = os.path.basename(os.path.dirname(glb)) + "/" + os.path.basename(glb)
    report_path = os.path.abspath(report_path or os.path.splitext(glb)[0] + ".json")
    if not shutil.which("node") or not os.path.isdir(os.path.join(ROOT, "node_modules", "draco3dgltf")):
        print("blender_facts: SKIP: node or node_modules/draco3dgltf missing, needed to read the file's own colours (scripts/setup --test)")
        sys.exit(SKIP)
    with open(report_path) as f:
        report = json.load(f)
    run = subprocess.run(["node", os.path.join(ROOT, "tests/js/glb_facts.mjs"), glb], capture_output=True, text=True)
    if run.returncode != 0:
        fail("glb_facts: " + run.stderr.strip())
    facts = json.loads(run.stdout)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    error = None
    try:
        bpy.ops.import_scene.gltf(filepath=glb)
    except Exception as e:  # the operator's report, as a RuntimeError
        lines = [l.strip() for l in str(e).strip().splitlines() if l.strip() and not l.strip().startswith("Location:")]
        error = lines[-1] if lines else str(e)
    objs = [o for o in bpy.data.objects if o.type == "MESH"]
    verts = sum(len(o.data.vertices) for o in objs)
    edges = sum(len(o.data.edges) for o in objs)
    faces = sum(len(o.data.polygons) for o in objs)
    corners = sum(len(o.data.loops) for o in objs)
    attrs = sorted({(a.name, a.domain, a.data_type) for o in objs for a in o.data.color_attributes})
    values, coloured = [], []  # each colour attribute's values, and its object
    for o in objs:
        for a in o.data.color_attributes:
            if len(a.data):
                c = np.empty(len(a.data) * 4, np.float32)
                a.data.foreach_get("color_srgb" if a.data_type == "BYTE_COLOR" else "color", c)
                values.append(c.reshape(-1, 4))
                coloured.append(o)
    version = bpy.app.version_string
    # The importer's traceback can leave Blender's log mid-line: start ours on a fresh one.
    sys.stdout.write("\n")
    if error:
        print('blender_facts: %s: Blender %s: not imported: "%s"; %d mesh objects' % (label, version, error, len(objs)))
    else:
        colours = "no colour attribute"
        if attrs:
            colours = "colour attributes %s" % ", ".join("%s %s %s" % a for a in attrs)
            if values:
                v = np.vstack(values)
                colours += " with values, sRGB min %s max %s" % (",".join("%.3f" % x for x in v.min(0)), ",".join("%.3f" % x for x in v.max(0)))
            else:
                colours += " holding no values"
        print("blender_facts: %s: Blender %s: imported, %d mesh objects, %d vertices, %d edges, %d faces, %d face corners, %s"
              % (label, version, len(objs), verts, edges, faces, corners, colours))

    if known:
        import re
        if not error:
            fail("expected the known failure /%s/ but Blender imported the file: its behaviour changed, update docs/clients.md's client table and this test" % known)
        if not re.search(known, error):
            fail('expected the known failure /%s/, Blender said "%s"' % (known, error))
        # What is left: nothing where the importer refuses a required extension before it builds anything
        # (meshopt); the core alone where it fails on the first compressed mesh (Draco's missing library):
        # an image's base quad is not compressed, and its node comes first.
        refused = "is not available on this addon version" in error
        want = 0 if refused else report["glb"].get("core", {}).get("primitives", 0)
        if len(objs) != want or any(not o.name.startswith("core") for o in objs):
            fail("the import failed but left %d mesh objects (%s; the report's core has %d)" % (len(objs), ", ".join(o.name for o in objs), want))
        print('blender_facts: KNOWN FAILURE (documented in docs/clients.md): %s does not import in Blender %s: "%s"' % (label, version, error))
        return
    if error:
        fail("import error: " + error)
    if report.get("settings", {}).get("geometry") == "shells":
        check_shells(glb, report_path, report, objs)
        return
    # The core (objects "core...": an image's opaque base layers drawn as one textured quad, alpha-clipped;
    # a sculpture's model) is counted apart from the strands, as felt's report counts glb (glb.core apart)
    # and glb_facts.mjs's "felt" facts do.
    core = report["glb"].get("core")
    cores = [o for o in objs if o.name.startswith("core")]
    objs = [o for o in objs if not o.name.startswith("core")]
    want_core = (core["primitives"], core["vertices"], core["triangles"]) if core else (0, 0, 0)
    got_core = (len(cores), sum(len(o.data.vertices) for o in cores), sum(sum(len(p.vertices) - 2 for p in o.data.polygons) for o in cores))
    if got_core != want_core:
        fail("core: %d mesh objects, %d vertices, %d triangles; the report's core %d, %d, %d" % (got_core + want_core))
    if core and report.get("kind") == "image":
        for o in cores:
            mat = o.active_material
            unlit, image, _, _ = unlit_texture(mat)
            if not unlit or not image or list(image.size) != list(report["output_size"]) or mat.blend_method != "CLIP":
                fail("base quad %s: unlit %s, texture %s (expected the output raster %s), blend %s (expected CLIP, the file's MASK)" % (
                    o.name, unlit, list(image.size) if image else None, report["output_size"], mat.blend_method if mat else None))
    verts = sum(len(o.data.vertices) for o in objs)
    edges = sum(len(o.data.edges) for o in objs)
    faces = sum(len(o.data.polygons) for o in objs)
    corners = sum(len(o.data.loops) for o in objs)
    values = [v for o, v in zip(coloured, values) if not o.name.startswith("core")]
    facts = dict(facts, **facts["felt"])
    lines = facts["modes"] == ["lines"]
    if len(objs) != report["glb"]["primitives"]:
        fail("%d mesh objects, report glb.primitives %d" % (len(objs), report["glb"]["primitives"]))
    if verts != report["glb"]["vertices"] or verts != facts["vertices"]:
        fail("vertices: Blender %d, report %d, file %d" % (verts, report["glb"]["vertices"], facts["vertices"]))
    if lines:
        # Every LINES index pair becomes an edge.
        if edges != facts["indices"] // 2 or faces != 0:
            fail("%d edges and %d faces, expected %d edges (the file's index pairs) and no faces" % (edges, faces, facts["indices"] // 2))
    elif faces != facts["indices"] // 3 or corners != facts["indices"]:
        fail("%d faces, %d corners; the file has %d triangles" % (faces, corners, facts["indices"] // 3))
    if no_line_colours:
        if not lines:
            fail("--no-line-colours is for LINES files")
        if values:
            fail("expected the known failure 'lines import without colours' but Blender now holds colour values: update docs/clients.md's client table and this test")
        print("blender_facts: KNOWN FAILURE (documented in docs/clients.md): %s imports in Blender %s as %d loose edges with no colours: the "
              "importer keeps COLOR_0 per face corner (%s) and edges have none" % (label, version, edges, ", ".join(a[0] for a in attrs) or "none"))
        return
    if not values:
        fail("no colour values imported")
    v = np.vstack(values)
    got = [(int(round(v.min(0)[k] * 255)), int(round(v.max(0)[k] * 255))) for k in range(4)]
    want = [(srgb_byte(facts["color"]["min"][k]), srgb_byte(facts["color"]["max"][k])) for k in range(3)]
    want.append((int(round(facts["color"]["min"][3] * 255)), int(round(facts["color"]["max"][3] * 255))))  # alpha stays linear
    for k in range(4):
        if abs(got[k][0] - want[k][0]) > 1 or abs(got[k][1] - want[k][1]) > 1:
            fail("colour channel %s: Blender sRGB bytes %d..%d, the file's COLOR_0 gives %d..%d" % ("rgba"[k], got[k][0], got[k][1], want[k][0], want[k][1]))
    print("blender_facts: ok " + label)


main()
