# --geometry shells (exporters/shells.cpp) in the real clients: felt writes shells for a 24x24
# `felt-sample photo` (its PNG preview beside them) and glTF-Validator, three.js, Babylon.js, Godot 3,
# model-viewer, glTF-Transform and Blender load them headless; three.js's front render must correlate
# with felt's own preview (>= 0.95 per channel; with linear blending, means within 8/255) and from 35
# degrees the top shell must move against the bottom one as their heights predict
# (tests/js/three_check.mjs). At the paper's size (a 256x256 input,
# --style paper) the file must stay within the budget: at most 32 MB of GPU texture memory (RGBA8 with
# mipmaps, the report's glb.shells.gpu_bytes) and a .glb of at most 8 MB.
#   ctest --test-dir build-<you> -L shells
set(SHELLS_DIR ${CMAKE_CURRENT_BINARY_DIR}/shells)
set(SHELLS_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")

add_test(NAME shells_sample_image
  COMMAND sh -c "mkdir -p '${SHELLS_DIR}' && \"$0\" photo '${SHELLS_DIR}/photo24.png' 24 && exec \"$0\" photo '${SHELLS_DIR}/photo256.png' 256" $<TARGET_FILE:felt-sample>)
set_tests_properties(shells_sample_image PROPERTIES FIXTURES_SETUP shells_image LABELS shells)

felt_add_run(shells_felt ${SHELLS_DIR}/photo24.png ${SHELLS_DIR}/s24 --geometry shells --no-vdb --quiet)
set_tests_properties(shells_felt PROPERTIES FIXTURES_REQUIRED shells_image FIXTURES_SETUP shells_glb LABELS shells)

macro(shells_client name)
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED shells_glb LABELS "shells;clients" SKIP_RETURN_CODE 77 TIMEOUT 300)
endmacro()
add_test(NAME shells_validator
  COMMAND sh -c "${SHELLS_NEED_NODE}; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltf-validator' ] || { echo 'SKIP: node_modules/gltf-validator missing (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SHELLS_DIR}/s24/photo24.glb)
shells_client(shells_validator)
add_test(NAME shells_three
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SHELLS_DIR}/s24/photo24.glb --screenshot ${SHELLS_DIR}/s24/three.png)
shells_client(shells_three)
add_test(NAME shells_three_linear
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SHELLS_DIR}/s24/photo24.glb --linear --screenshot ${SHELLS_DIR}/s24/three-linear.png)
shells_client(shells_three_linear)
add_test(NAME shells_babylon
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs
    ${SHELLS_DIR}/s24/photo24.glb --screenshot ${SHELLS_DIR}/s24/babylon.png)
shells_client(shells_babylon)
add_test(NAME shells_godot
  COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${SHELLS_DIR}/s24/photo24.glb --work ${SHELLS_DIR}/s24/godot)
shells_client(shells_godot)
# model-viewer, glTF-Transform and Blender's own importer (the checks clients.cmake runs on every other
# mode), each judged on shells by tests/js/lib/shells.mjs: counts, textures at the report's size, blended,
# double-sided, unlit, drawn bottom to top at the report's heights, and a colour fact (model-viewer: its
# front screenshot against felt's preview; glTF-Transform and Blender: each texture the file's PNG
# decoded independently, composited in the client's order over its base into felt's preview).
add_test(NAME shells_modelviewer
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/model_viewer_check.mjs
    ${SHELLS_DIR}/s24/photo24.glb --screenshot ${SHELLS_DIR}/s24/model-viewer.png)
shells_client(shells_modelviewer)
add_test(NAME shells_gltftransform
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/gltftransform_check.mjs
    ${SHELLS_DIR}/s24/photo24.glb)
shells_client(shells_gltftransform)
add_test(NAME shells_blender
  COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/blender/blender_facts.py ${SHELLS_DIR}/s24/photo24.glb)
shells_client(shells_blender)

# The paper's size: the budget, from the report (and the file's own size).
felt_add_run(shells_felt_paper ${SHELLS_DIR}/photo256.png ${SHELLS_DIR}/s256 --style paper --geometry shells --no-vdb --no-preview --quiet)
set_tests_properties(shells_felt_paper PROPERTIES FIXTURES_REQUIRED shells_image FIXTURES_SETUP shells_paper LABELS shells)
add_test(NAME shells_paper_budget
  COMMAND python3 -c "import json, os, sys; r = json.load(open(sys.argv[1])); g = r['glb']; s = g['shells']; b = os.path.getsize(sys.argv[2]); print('shells at the paper size: %d textures %dx%d, %.1f MB GPU, .glb %.2f MB' % (s['textures'], s['width'], s['height'], s['gpu_bytes'] / 1e6, b / 1e6)); sys.exit(0 if s['gpu_bytes'] <= 32e6 and b <= 8e6 and b == g['bytes'] and s['width'] * s['height'] * 4 * 4 / 3 * s['textures'] <= s['gpu_bytes'] + 1 else 1)"
    ${SHELLS_DIR}/s256/photo256.json ${SHELLS_DIR}/s256/photo256.glb)
set_tests_properties(shells_paper_budget PROPERTIES FIXTURES_REQUIRED shells_paper LABELS shells)

# Shells that need no sorting and a lit felt (issue 30; docs/engines.md). --shell-alpha hashed: each
# texel kept or dropped by a hashed threshold, alphaMode MASK. three.js: every shell alpha-tested and
# depth-written, the front render with the shells in reversed order the same picture pixel for pixel,
# and it correlates >= 0.97 per channel with felt's preview and with the blended shells' render
# (shells_three_linear's screenshot, same size and view); Babylon.js alpha-tests them; model-viewer
# loads and draws them (>= 0.97 with the preview); Godot 3 alpha-scissors them; glTF-Validator: no error.
#   ctest --test-dir build -R 'shells_(hashed|lit)'
set_tests_properties(shells_three_linear PROPERTIES FIXTURES_SETUP shells_linear_shot)
felt_add_run(shells_felt_hashed ${SHELLS_DIR}/photo24.png ${SHELLS_DIR}/h24 --geometry shells --shell-alpha hashed --no-vdb --quiet)
set_tests_properties(shells_felt_hashed PROPERTIES FIXTURES_REQUIRED shells_image FIXTURES_SETUP shells_hashed LABELS shells)
macro(shells_client_of name fixture)
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED "${fixture}" LABELS "shells;clients" SKIP_RETURN_CODE 77 TIMEOUT 300)
endmacro()
add_test(NAME shells_hashed_validator
  COMMAND sh -c "${SHELLS_NEED_NODE}; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltf-validator' ] || { echo 'SKIP: node_modules/gltf-validator missing (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SHELLS_DIR}/h24/photo24.glb)
shells_client_of(shells_hashed_validator shells_hashed)
add_test(NAME shells_hashed_three
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SHELLS_DIR}/h24/photo24.glb --min-r 0.97 --compare-shot ${SHELLS_DIR}/s24/three-linear.png --compare-shot-min-r 0.97
    --screenshot ${SHELLS_DIR}/h24/three.png)
shells_client_of(shells_hashed_three "shells_hashed;shells_linear_shot")
add_test(NAME shells_hashed_babylon
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs
    ${SHELLS_DIR}/h24/photo24.glb --screenshot ${SHELLS_DIR}/h24/babylon.png)
shells_client_of(shells_hashed_babylon shells_hashed)
add_test(NAME shells_hashed_modelviewer
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/model_viewer_check.mjs
    ${SHELLS_DIR}/h24/photo24.glb --screenshot ${SHELLS_DIR}/h24/model-viewer.png)
shells_client_of(shells_hashed_modelviewer shells_hashed)
# Godot 3: MASK imported as alpha scissor at 0.5, not transparent (tests/godot/godot_check.py).
add_test(NAME shells_hashed_godot
  COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${SHELLS_DIR}/h24/photo24.glb --work ${SHELLS_DIR}/h24/godot)
shells_client_of(shells_hashed_godot shells_hashed)
# glTF-Transform and Blender's own importer: alpha-tested (not blended), each texture the file's PNG, the
# textures composited by height the preview on block means (lib/shells.mjs, checkShellPixels).
add_test(NAME shells_hashed_gltftransform
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/gltftransform_check.mjs
    ${SHELLS_DIR}/h24/photo24.glb)
shells_client_of(shells_hashed_gltftransform shells_hashed)
add_test(NAME shells_hashed_blender
  COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/blender/blender_facts.py ${SHELLS_DIR}/h24/photo24.glb)
shells_client_of(shells_hashed_blender shells_hashed)

# --material lit: the wool's own colour, lit, KHR_materials_sheen from the style (--style silk here: its
# sheen is the shiniest). glTF-Validator: no error; three.js: every shell a MeshPhysicalMaterial with sheen
# > 0 and the file's factors, and its render under felt's light (the report's --light, --ambient,
# --diffuse) correlating >= 0.9 with felt's preview; Babylon.js: sheen.isEnabled, the file's roughness.
felt_add_run(shells_felt_lit ${SHELLS_DIR}/photo24.png ${SHELLS_DIR}/l24 --geometry shells --material lit --style silk --no-vdb --quiet)
set_tests_properties(shells_felt_lit PROPERTIES FIXTURES_REQUIRED shells_image FIXTURES_SETUP shells_lit LABELS shells)
add_test(NAME shells_lit_validator
  COMMAND sh -c "${SHELLS_NEED_NODE}; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltf-validator' ] || { echo 'SKIP: node_modules/gltf-validator missing (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SHELLS_DIR}/l24/photo24.glb)
shells_client_of(shells_lit_validator shells_lit)
add_test(NAME shells_lit_three
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SHELLS_DIR}/l24/photo24.glb --linear --min-r 0.9 --screenshot ${SHELLS_DIR}/l24/three.png)
shells_client_of(shells_lit_three shells_lit)
add_test(NAME shells_lit_babylon
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs
    ${SHELLS_DIR}/l24/photo24.glb --screenshot ${SHELLS_DIR}/l24/babylon.png)
shells_client_of(shells_lit_babylon shells_lit)

# --target engine: hashed shells by default (--shell-alpha auto), so any draw order gives the same picture.
felt_add_run(shells_felt_engine ${SHELLS_DIR}/photo24.png ${SHELLS_DIR}/e24 --target engine --no-vdb --quiet)
set_tests_properties(shells_felt_engine PROPERTIES FIXTURES_REQUIRED shells_image FIXTURES_SETUP shells_engine LABELS shells)
add_test(NAME shells_engine_three
  COMMAND sh -c "${SHELLS_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SHELLS_DIR}/e24/photo24.glb --min-r 0.97 --screenshot ${SHELLS_DIR}/e24/three.png)
shells_client_of(shells_engine_three shells_engine)
add_test(NAME shells_engine_is_hashed
  COMMAND python3 -c "import json, struct, sys; d = open(sys.argv[1], 'rb').read(); n = struct.unpack_from('<I', d, 12)[0]; m = [x for x in json.loads(d[20:20 + n])['materials'] if x['name'].startswith('shell')]; print('--target engine: shell materials', sorted({x.get('alphaMode') for x in m})); sys.exit(0 if m and all(x.get('alphaMode') == 'MASK' and x.get('alphaCutoff') == 0.5 for x in m) else 1)"
    ${SHELLS_DIR}/e24/photo24.glb)
set_tests_properties(shells_engine_is_hashed PROPERTIES FIXTURES_REQUIRED shells_engine LABELS shells)
