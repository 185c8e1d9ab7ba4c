# Real glTF clients on every felt glTF mode (--compress draco|meshopt|none x --geometry lines|ribbons):
# Babylon.js and Google model-viewer in headless Debian Chromium, glTF-Transform, Godot 3's editor
# import, Blender's own importer, and three.js where viewer.cmake leaves a mode out. Each check reports
# counts and COLOR_0 values and compares them with felt's report and with the file itself
# (tests/js/glb_facts.mjs, the compressors' reference decoders); docs/clients.md's client table ("Viewing the
# output") is these tests' results. Test names: clients_<client>_<mode>.
#   ctest --test-dir build-<you> -L clients      (or -L babylon, modelviewer, gltftransform, godot, blender, three)
# Where a client fails on a mode, its test passes only while the client fails exactly as measured and
# documented (--known-failure / --no-line-colours, printed as "KNOWN FAILURE"), so a change in
# the client's behaviour fails the test and the table gets updated.
# A missing client exits 77 (reported as skipped, with the reason): scripts/setup --test installs them
# all (Debian: chromium, godot3-server, blender; npm: the root package.json and tests/js/model-viewer/).

set(CLIENTS_DIR ${CMAKE_CURRENT_BINARY_DIR}/clients)
set(CLIENTS_MODES draco meshopt none draco_ribbons meshopt_ribbons none_ribbons)
set(CLIENTS_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")

add_test(NAME clients_sample_image
  COMMAND sh -c "mkdir -p '${CLIENTS_DIR}' && exec \"$0\" photo '${CLIENTS_DIR}/photo24.png' 24" $<TARGET_FILE:felt-sample>)
set_tests_properties(clients_sample_image PROPERTIES FIXTURES_SETUP clients_image LABELS clients)

# 24x24 input: 12 layers; the bottom 8 (opaque) are the core's textured quad (4 vertices, 2 triangles;
# --no-base-quad keeps them strands), the top 4 hold 14471 line vertices, 24334 indices (ribbons 28942,
# 73002; Draco's lines 24342 indices) as each report's glb says, which every check asserts.
foreach(mode ${CLIENTS_MODES})
  string(REGEX MATCH "^[a-z]+" compress ${mode})
  set(flags --compress ${compress})
  if(mode MATCHES "_ribbons$")
    list(APPEND flags --geometry ribbons)
  endif()
  felt_add_run(clients_felt_${mode} ${CLIENTS_DIR}/photo24.png ${CLIENTS_DIR}/${mode} ${flags} --no-vdb --quiet)
  set_tests_properties(clients_felt_${mode} PROPERTIES
    FIXTURES_REQUIRED clients_image FIXTURES_SETUP clients_glb_${mode} LABELS clients)
endforeach()

# The properties of client test clients_<client>_<mode>: it reads that mode's .glb.
macro(clients_props client mode timeout)
  set_tests_properties(clients_${client}_${mode} PROPERTIES FIXTURES_REQUIRED clients_glb_${mode}
    LABELS "clients;${client}" SKIP_RETURN_CODE 77 TIMEOUT ${timeout})
endmacro()

# What each client is expected to do with each mode: nothing set, the file must load and match; else the
# check's options that assert the failure measured (each documented in docs/clients.md's client table).

# Babylon.js (tests/js/babylon_check.mjs): Draco lines are refused. Every other mode must draw each layer
# with its strand alpha: Draco ribbons carry it in their materials (Babylon ignores a Draco COLOR_0's alpha).
set(BABYLON_draco --known-failure "/meshes/0/primitives/0: Unsupported mode 1")
foreach(mode ${CLIENTS_MODES})
  add_test(NAME clients_babylon_${mode}
    COMMAND sh -c "${CLIENTS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs
      ${CLIENTS_DIR}/${mode}/photo24.glb --screenshot ${CLIENTS_DIR}/${mode}/babylon.png ${BABYLON_${mode}})
  clients_props(babylon ${mode} 120)
endforeach()

# Google model-viewer (tests/js/model_viewer_check.mjs): every mode loads.
foreach(mode ${CLIENTS_MODES})
  add_test(NAME clients_modelviewer_${mode}
    COMMAND sh -c "${CLIENTS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/model_viewer_check.mjs
      ${CLIENTS_DIR}/${mode}/photo24.glb --screenshot ${CLIENTS_DIR}/${mode}/model-viewer.png)
  clients_props(modelviewer ${mode} 120)
endforeach()

# glTF-Transform (tests/js/gltftransform_check.mjs): every mode loads.
foreach(mode ${CLIENTS_MODES})
  add_test(NAME clients_gltftransform_${mode}
    COMMAND sh -c "${CLIENTS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/gltftransform_check.mjs
      ${CLIENTS_DIR}/${mode}/photo24.glb)
  clients_props(gltftransform ${mode} 120)
endforeach()

# Godot 3 (tests/godot/godot_check.py): compressed files import as empty scenes, plain ones with their
# colours right but unused by the material (a u8 COLOR_0, --colors u8, reads as 0 or 1: clients_godot_none_u8). Two Godot runs per test, each stopped by the check at its own 120 s limit.
foreach(mode draco meshopt draco_ribbons meshopt_ribbons)
  set(GODOT_${mode} --known-failure empty-scene)
endforeach()
# --compress none writes a float COLOR_0 (--colors auto), which Godot reads right; its material still
# ignores the vertex colours.
set(GODOT_none --known-failure material)
set(GODOT_none_ribbons --known-failure material)
foreach(mode ${CLIENTS_MODES})
  add_test(NAME clients_godot_${mode}
    COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${CLIENTS_DIR}/${mode}/photo24.glb --work ${CLIENTS_DIR}/${mode}/godot ${GODOT_${mode}})
  clients_props(godot ${mode} 300)
endforeach()

# Blender's own glTF importer (tests/blender/blender_facts.py; viewer.cmake renders with felt's script):
# no Draco library, no meshopt, lines without colours; plain ribbons import.
set(BLENDER_draco --known-failure "libextern_draco.so: cannot open shared object file")
set(BLENDER_draco_ribbons ${BLENDER_draco})
set(BLENDER_meshopt --known-failure "Extension EXT_meshopt_compression is not available on this addon version")
set(BLENDER_meshopt_ribbons ${BLENDER_meshopt})
set(BLENDER_none --no-line-colours)
foreach(mode ${CLIENTS_MODES})
  add_test(NAME clients_blender_${mode}
    COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/blender/blender_facts.py ${CLIENTS_DIR}/${mode}/photo24.glb ${BLENDER_${mode}})
  clients_props(blender ${mode} 120)
endforeach()

# three.js (the viewer, tests/js/three_check.mjs): viewer.cmake checks draco, meshopt, none and draco
# ribbons; these two complete its row.
foreach(mode meshopt_ribbons none_ribbons)
  add_test(NAME clients_three_${mode}
    COMMAND sh -c "${CLIENTS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
      ${CLIENTS_DIR}/${mode}/photo24.glb --screenshot ${CLIENTS_DIR}/${mode}/three.png)
  clients_props(three ${mode} 120)
endforeach()

# --colors u8 on --compress none (the encoding before --colors auto chose float for it): Godot reads each
# channel as 0 or 1. Kept so docs/clients.md's colour table stays measured.
felt_add_run(clients_felt_none_u8 ${CLIENTS_DIR}/photo24.png ${CLIENTS_DIR}/none_u8 --compress none --colors u8 --no-vdb --quiet)
set_tests_properties(clients_felt_none_u8 PROPERTIES FIXTURES_REQUIRED clients_image FIXTURES_SETUP clients_glb_none_u8 LABELS clients)
add_test(NAME clients_godot_none_u8
  COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${CLIENTS_DIR}/none_u8/photo24.glb --work ${CLIENTS_DIR}/none_u8/godot --known-failure colours)
clients_props(godot none_u8 300)
