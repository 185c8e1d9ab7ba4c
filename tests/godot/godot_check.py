#!/usr/bin/env python3
"""Godot 3 check of a felt .glb: Godot's own editor imports it, a GDScript reports what Godot built.

  python3 tests/godot/godot_check.py GLB [--report JSON] [--work DIR] [--timeout SECONDS]
          [--known-failure empty-scene|colours]

Godot 3.2 imports glTF only in its editor, so GLB is copied into a fresh project in DIR (default: a
temporary folder) and `godot3-server --editor --quit` imports it there. That editor can hang after the
import has finished: it runs in its own process group, and once the import's .md5 stamp exists (or
--timeout passes) the group is killed by its PID. Then `godot3-server --script inspect.gd` loads the
imported scene and prints its mesh nodes and surfaces (tests/godot/inspect.gd).

Prints one line of facts: mesh nodes, surfaces, primitive type, vertex and index counts, COLOR_0 min/max
per channel, the material's flags, and the first import error in Godot's log. With no --known-failure
every fact must match felt's report (<stem>.json) and the file's contents (tests/js/glb_facts.mjs).
--known-failure documents a failure measured in Godot 3.2.3 (docs/clients.md); the check
fails if Godot stops failing that way, so a change is noticed:
  empty-scene  the import "succeeds" with one mesh node per layer and no surfaces, and the only sign is an
               ERROR from Godot's glTF importer in its log (Draco and meshopt files)
  colours      counts right, but each COLOR_0 channel reads as 0 or 1 (exactly min(byte, 1)), and the
               material neither uses the vertex colours nor is unshaded (KHR_materials_unlit ignored)
  material     counts and COLOR_0 right (float COLOR_0, felt's default for --compress none), but the
               material neither uses the vertex colours nor is unshaded (KHR_materials_unlit ignored)
Godot keeps vertex colours as 8-bit values, truncated: a float COLOR_0 is read within 1/255 below.
Exit 0: as expected; 1: a check failed ("godot_check: FAIL <file>: <what>"); 77: cannot run here.
"""
import glob
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time

SKIP = 77
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PRIMITIVE = {0: "points", 1: "lines", 2: "line_strip", 3: "line_loop", 4: "triangles", 5: "triangle_strip", 6: "triangle_fan"}
TOL = 0.5 / 255 + 1e-6

label = "?"


def surface_facts(surfaces):
    """Totals over Godot's surfaces: vertices, indices, primitive types, COLOR_0's per-channel min and max
    (None without COLOR_0), its values strictly between 0 and 1 per channel, and the materials' flags."""
    verts = sum(s["vertices"] for s in surfaces)
    idx = sum(s["indices"] for s in surfaces)
    prims = sorted({PRIMITIVE.get(s["primitive"], str(s["primitive"])) for s in surfaces})
    lo = [min(s["color_min"][k] for s in surfaces if "color_min" in s) for k in range(4)] if any("color_min" in s for s in surfaces) else None
    hi = [max(s["color_max"][k] for s in surfaces if "color_max" in s) for k in range(4)] if lo else None
    between = [sum(s.get("color_between_0_and_1", [0] * 4)[k] for s in surfaces) for k in range(4)]
    mats = sorted({(s.get("material"), s.get("vertex_color_use_as_albedo"), s.get("unshaded"), s.get("transparent")) for s in surfaces})
    return verts, idx, prims, lo, hi, between, mats


def fail(msg):
    print("godot_check: FAIL %s: %s" % (label, msg), file=sys.stderr)
    sys.exit(1)


def skip(msg):
    print("godot_check: SKIP: " + msg, file=sys.stderr)
    sys.exit(SKIP)


def godot_binary():
    for name in ("godot3-server", "godot3-runner", "godot3"):
        path = shutil.which(name)
        if path:
            return path
    return None


def stop_group(p):
    """Ends the process group p leads (its PID is the group's id): TERM, then KILL."""
    if p.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        try:
            p.wait(wait)
            return
        except subprocess.TimeoutExpired:
            pass


def run(cmd, log_path, env, timeout, finished=None, grace=1.0):
    """Runs cmd in its own session; returns (how, seconds): 'exited N', 'killed after finishing' or 'timeout'."""
    t0 = time.monotonic()
    with open(log_path, "w") as log:
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                             start_new_session=True)
        done_at = None
        try:
            while True:
                rc = p.poll()
                now = time.monotonic()
                if rc is not None:
                    return "exited %d" % rc, now - t0
                if finished and done_at is None and finished():
                    done_at = now
                if done_at is not None and now - done_at >= grace:
                    return "killed after finishing", now - t0
                if now - t0 > timeout:
                    return "timeout", now - t0
                time.sleep(0.1)
        finally:
            stop_group(p)


def main():
    global label
    args = sys.argv[1:]
    glb = report_path = work = known = None
    timeout = 120.0
    i = 0
    while i < len(args):
        a = args[i]
        if a in ("--report", "--work", "--timeout", "--known-failure") and i + 1 < len(args):
            v = args[i + 1]
            if a == "--report":
                report_path = v
            elif a == "--work":
                work = v
            elif a == "--timeout":
                timeout = float(v)
            else:
                known = v
            i += 2
            continue
        if a.startswith("--") or glb:
            print(__doc__, file=sys.stderr)
            sys.exit(2)
        glb = a
        i += 1
    if not glb or known not in (None, "empty-scene", "colours", "material"):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    glb = os.path.abspath(glb)
    label = os.path.basename(os.path.dirname(glb)) + "/" + os.path.basename(glb)
    report_path = os.path.abspath(report_path or os.path.splitext(glb)[0] + ".json")

    godot = godot_binary()
    if not godot:
        skip("no godot3-server on PATH (scripts/setup --test installs Debian's godot3-server)")
    if not shutil.which("node") or not os.path.isdir(os.path.join(ROOT, "node_modules", "draco3dgltf")):
        skip("node or node_modules/draco3dgltf missing, needed to read the file's own colours (scripts/setup --test)")
    if not os.path.exists(glb):
        fail("no such file " + glb)
    with open(report_path) as f:
        report = json.load(f)
    try:
        facts = json.loads(subprocess.run(["node", os.path.join(ROOT, "tests/js/glb_facts.mjs"), glb], check=True,
                                          capture_output=True, text=True).stdout)
    except subprocess.CalledProcessError as e:
        fail("glb_facts: " + e.stderr.strip())
    version = subprocess.run([godot, "--version"], capture_output=True, text=True, stdin=subprocess.DEVNULL,
                             timeout=30).stdout.strip().splitlines()[-1]

    own_work = work is None
    work = os.path.abspath(work or tempfile.mkdtemp(prefix="felt-godot-"))
    proj = os.path.join(work, "project")
    shutil.rmtree(proj, ignore_errors=True)
    os.makedirs(proj)
    shutil.copy(glb, os.path.join(proj, "felt.glb"))
    shutil.copy(os.path.join(HERE, "inspect.gd"), os.path.join(proj, "inspect.gd"))
    with open(os.path.join(proj, "project.godot"), "w") as f:
        f.write('config_version=4\n\n[application]\n\nconfig/name="felt check"\n')
    # Godot keeps editor settings under $HOME / XDG folders: one private set per run.
    home = os.path.join(work, "home")
    os.makedirs(home, exist_ok=True)
    env = dict(os.environ, HOME=home, XDG_CONFIG_HOME=os.path.join(home, "config"),
               XDG_DATA_HOME=os.path.join(home, "data"), XDG_CACHE_HOME=os.path.join(home, "cache"))

    stamp = lambda: glob.glob(os.path.join(proj, ".import", "felt.glb-*.md5"))
    import_log = os.path.join(work, "import.log")
    # Godot 3.2's editor now and then aborts its file-system scan at start ("Scan thread aborted") and
    # quits without importing anything (seen twice in clean-clone CI runs, 2.0-2.7 s; the same file then
    # imported in every rerun). Only that symptom is retried, at most twice; the import must still happen.
    for attempt in range(3):
        how, secs = run([godot, "--path", proj, "--editor", "--quit"], import_log, env, timeout, finished=stamp)
        if stamp():
            break
        with open(import_log, errors="replace") as f:
            aborted = "Scan thread aborted" in f.read()
        if not aborted or attempt == 2:
            fail("the editor did not import felt.glb (%s after %.1f s%s); log %s" %
                 (how, secs, ", scan aborted %d times" % (attempt + 1) if aborted else "", import_log))
        print("godot_check: %s: the editor's scan aborted without an import (%.1f s); trying again" % (label, secs))
    with open(import_log, errors="replace") as f:
        log_lines = f.read().splitlines()
    import_errors = [l.strip() for n, l in enumerate(log_lines) if l.startswith("ERROR:") and n + 1 < len(log_lines)
                     and "editor_scene_importer_gltf" in log_lines[n + 1]]
    inspect_log = os.path.join(work, "inspect.log")
    done = lambda: os.path.exists(inspect_log) and "FELT_DONE" in open(inspect_log, errors="replace").read()
    how2, secs2 = run([godot, "--path", proj, "--script", "res://inspect.gd"], inspect_log, env, timeout, finished=done)
    with open(inspect_log, errors="replace") as f:
        out = [json.loads(l[5:]) for l in f.read().splitlines() if l.startswith("FELT {")]
    if not done():
        fail("inspect.gd did not finish (%s after %.1f s); log %s" % (how2, secs2, inspect_log))
    if own_work:
        shutil.rmtree(work, ignore_errors=True)

    nodes = [o for o in out if "surfaces" in o]
    surfaces = [o for o in out if "surface" in o]
    verts, idx, prims, lo, hi, between, mats = surface_facts(surfaces)
    f3 = lambda v: ",".join("%.3f" % x for x in v)
    line = "%d mesh nodes, %d surfaces" % (len(nodes), len(surfaces))
    if surfaces:
        line += ", %s, %d vertices, %d indices" % ("/".join(prims), verts, idx)
        line += (", COLOR_0 min %s max %s (%s values strictly between 0 and 1 per channel)" % (f3(lo), f3(hi), ",".join(map(str, between)))
                 if lo else ", no COLOR_0")
        line += ", material " + "; ".join("%s vertex_color_use_as_albedo=%s unshaded=%s transparent=%s" % m for m in mats)
    if import_errors:
        line += '; %d glTF import errors in the log, first: "%s"' % (len(import_errors), import_errors[0])
    print("godot_check: %s: Godot %s: import %s in %.1f s: %s" % (label, version, how, secs, line))

    if report["settings"].get("geometry") == "shells":
        # Textured quads, no COLOR_0: one surface per mesh, triangles, each shell's albedo texture at the
        # report's size, transparent; every material double-sided (cull mode 2, disabled).
        # A sculpture's shells lie over its core (node "core", opaque, its own texture): counted apart.
        sh = report["glb"]["shells"]
        core = report["glb"].get("core", {"primitives": 0, "vertices": 0, "triangles": 0})
        if import_errors:
            fail("glTF import errors in Godot's log: " + import_errors[0])
        want = (report["glb"]["primitives"] + core["primitives"], report["glb"]["vertices"] + core["vertices"],
                report["glb"]["indices"] + 3 * core["triangles"])
        if (len(surfaces), verts, idx) != want:
            fail("%d surfaces, %d vertices, %d indices; report %d, %d, %d" % ((len(surfaces), verts, idx) + want))
        if prims != ["triangles"]:
            fail("primitive types %s, expected triangles" % prims)
        textured = [s for s in surfaces if "albedo_texture" in s and not str(s["node"]).startswith("core")]
        if len(textured) != sh["textures"]:
            fail("%d surfaces with an albedo texture, report %d shells" % (len(textured), sh["textures"]))
        # Hashed shells (the file's shell materials alphaMode MASK, --shell-alpha hashed): alpha scissor at
        # the file's cutoff, not transparent (opaque and depth-tested, so no sort is needed).
        with open(glb, "rb") as fh:
            data = fh.read()
        jlen = struct.unpack_from("<I", data, 12)[0]
        masked = any(m.get("alphaMode") == "MASK" for m in json.loads(data[20:20 + jlen]).get("materials", []))
        for s in textured:
            if s["albedo_texture"] != [sh["width"], sh["height"]]:
                fail("surface %s texture %s, report %dx%d" % (s["node"], s["albedo_texture"], sh["width"], sh["height"]))
            if masked:
                if s.get("transparent") or not s.get("alpha_scissor") or abs(s.get("alpha_scissor_threshold", 0) - 0.5) > 1e-6:
                    fail("shell surface %s is not alpha-scissored at 0.5 without transparency (transparent %s, scissor %s at %s)" % (
                        s["node"], s.get("transparent"), s.get("alpha_scissor"), s.get("alpha_scissor_threshold")))
            elif not s.get("transparent"):
                fail("shell surface %s is not transparent" % s["node"])
        if any(s.get("cull_mode") != 2 for s in surfaces):
            fail("a material culls faces (the file asks for double-sided): %s" % [s.get("cull_mode") for s in surfaces])
        print("godot_check: ok %s: %d shells %dx%d + %s, %s, double-sided (unshaded: %s)" % (
            label, len(textured), sh["width"], sh["height"], "core" if report["glb"].get("core") else "base",
            "alpha scissor 0.5 (MASK)" if masked else "transparent",
            ",".join(str(s.get("unshaded")) for s in surfaces)))
        return

    # The core (node "core": an image's opaque base layers drawn as one textured quad, alpha-scissored;
    # a sculpture's model) is counted apart from the strands, as felt's report counts glb (glb.core
    # apart) and glb_facts.mjs's "felt" facts do: its surfaces against the report's glb.core.
    core = report["glb"].get("core")
    is_core = lambda o: str(o["node"]).startswith("core")
    core_nodes, core_surfaces = [o for o in nodes if is_core(o)], [s for s in surfaces if is_core(s)]
    nodes, surfaces = [o for o in nodes if not is_core(o)], [s for s in surfaces if not is_core(s)]
    ffacts = facts["felt"]

    def check_core():
        want = (core["primitives"], core["vertices"], 3 * core["triangles"]) if core else (0, 0, 0)
        got = (len(core_surfaces), sum(s["vertices"] for s in core_surfaces), sum(s["indices"] for s in core_surfaces))
        if len(core_nodes) != want[0] or got != want:
            fail("core: %d mesh nodes, %d surfaces, %d vertices, %d indices; the report's core %d primitives, %d vertices, %d indices" % (
                (len(core_nodes),) + got + want))
        if any(PRIMITIVE.get(s["primitive"]) != "triangles" for s in core_surfaces):
            fail("a core surface is not triangles")
        if core and report.get("kind") == "image":
            for s in core_surfaces:
                if s.get("albedo_texture") != list(report["output_size"]) or s.get("transparent") or not s.get("alpha_scissor") \
                        or abs(s.get("alpha_scissor_threshold", 0) - 0.5) > 1e-6:
                    fail("base quad surface %s: texture %s (expected the output raster %s), transparent %s, alpha scissor %s at %s "
                         "(expected alpha-scissored at 0.5, MASK)" % (s["node"], s.get("albedo_texture"), report["output_size"],
                                                                        s.get("transparent"), s.get("alpha_scissor"), s.get("alpha_scissor_threshold")))

    # Recomputed over the strands' surfaces alone.
    verts, idx, prims, lo, hi, between, mats = surface_facts(surfaces)

    want_prim = {"lines": "lines", "triangles": "triangles"}[ffacts["modes"][0]]
    if known == "empty-scene":
        # The core (not compressed) is built; no strand surface.
        if surfaces:
            fail("expected the known failure 'empty scene' but Godot built %d surfaces: its behaviour changed, update docs/clients.md's client table and this test" % len(surfaces))
        check_core()
        if len(nodes) != report["glb"]["primitives"]:
            fail("%d mesh nodes, expected one per layer (%d)" % (len(nodes), report["glb"]["primitives"]))
        if not import_errors:
            fail("no glTF import error in Godot's log")
        print("godot_check: KNOWN FAILURE (documented in docs/clients.md): %s imports in Godot %s as %d mesh nodes with no strand surfaces%s; "
              "the only sign is its log: %s" % (label, version, len(nodes), " (the core's %d built)" % len(core_surfaces) if core else "", import_errors[0]))
        return
    if import_errors:
        fail("glTF import errors in Godot's log: " + import_errors[0])
    # Counts: what Godot built must be what felt wrote.
    check_core()
    if len(nodes) != report["glb"]["primitives"] or len(surfaces) != report["glb"]["primitives"]:
        fail("%d mesh nodes, %d surfaces; report glb.primitives %d" % (len(nodes), len(surfaces), report["glb"]["primitives"]))
    if verts != report["glb"]["vertices"] or verts != ffacts["vertices"]:
        fail("vertices: Godot %d, report %d, file %d" % (verts, report["glb"]["vertices"], ffacts["vertices"]))
    if idx != report["glb"]["indices"] or idx != ffacts["indices"]:
        fail("indices: Godot %d, report %d, file %d" % (idx, report["glb"]["indices"], ffacts["indices"]))
    if prims != [want_prim]:
        fail("primitive types %s, expected %s" % (prims, want_prim))
    if not lo or any(s["colors"] != s["vertices"] for s in surfaces):
        fail("COLOR_0 missing on some surface")
    fmin, fmax = ffacts["color"]["min"], ffacts["color"]["max"]
    # Godot stores vertex colours in 8 bits, truncating: a float file's values come back up to 1/255 lower.
    if ffacts["color"].get("componentType") == 5126:
        right = all(-1.0 / 255 - 1e-6 <= lo[k] - fmin[k] <= 1e-6 and -1.0 / 255 - 1e-6 <= hi[k] - fmax[k] <= 1e-6 for k in range(4))
    else:
        right = all(abs(lo[k] - fmin[k]) <= TOL and abs(hi[k] - fmax[k]) <= TOL for k in range(4))
    if known == "colours":
        if right:
            fail("expected the known failure 'colours read as 0 or 1' but Godot reads COLOR_0 right now: update docs/clients.md's client table and this test")
        # Godot 3.2.3 reads normalized unsigned bytes without dividing by 255 and clamps to [0, 1]: each
        # channel is exactly min(byte, 1), i.e. 0 where the byte is 0, else 1.
        if any(between):
            fail("colours: %s values strictly between 0 and 1, expected the known 0-or-1 reading" % between)
        want_lo = [0.0 if fmin[k] == 0 else 1.0 for k in range(4)]
        want_hi = [0.0 if fmax[k] == 0 else 1.0 for k in range(4)]
        if lo != want_lo or hi != want_hi:
            fail("colours %s..%s, the 0-or-1 reading of the file's %s..%s predicts %s..%s" % (lo, hi, f3(fmin), f3(fmax), want_lo, want_hi))
        if any(m[1] or m[2] for m in mats):
            fail("expected the known failure 'material ignores vertex colours and unlit' but a material now uses them (%s): update docs/clients.md and this test" % mats)
        print("godot_check: KNOWN FAILURE (documented in docs/clients.md): %s in Godot %s: counts right, but COLOR_0 reads as 0 or 1 per channel "
              "(file %s..%s, Godot %s..%s) and the material ignores vertex colours and KHR_materials_unlit" % (label, version, f3(fmin), f3(fmax), f3(lo), f3(hi)))
        return
    if not right:
        fail("COLOR_0: Godot %s..%s, file %s..%s" % (f3(lo), f3(hi), f3(fmin), f3(fmax)))
    if known == "material":
        if any(m[1] or m[2] for m in mats):
            fail("expected the known failure 'material ignores vertex colours and unlit' but a material now uses them (%s): update docs/clients.md and this test" % mats)
        print("godot_check: KNOWN FAILURE (documented in docs/clients.md): %s in Godot %s: counts and COLOR_0 right (file %s..%s, Godot %s..%s), "
              "but the material ignores vertex colours and KHR_materials_unlit" % (label, version, f3(fmin), f3(fmax), f3(lo), f3(hi)))
        return
    if not all(m[1] and m[3] for m in mats):
        fail("material does not use the vertex colours with transparency: %s" % mats)
    print("godot_check: ok " + label)


if __name__ == "__main__":
    main()
