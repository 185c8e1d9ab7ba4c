# Felt sculptures, whole tool: felt-sample writes its test models (a striped UV sphere, a torus with the
# photo-like picture, a checkered cube with hard edges) as .glb, felt grows felt on them, and real clients
# judge the outputs: glTF-Validator (0 errors, counts equal the report's, core included), three.js in
# headless Chromium (the fibre layers and the core mesh with the report's counts), vdb_print (both grids).
# Same seed, same bytes at --threads 1 and 2.
#   ctest --test-dir build-<you> -L sculpture
# The client tests exit 77 (skipped, reason printed) when their client is missing (scripts/setup --test).

set(SCULPT_DIR ${CMAKE_CURRENT_BINARY_DIR}/sculpture)
add_test(NAME sculpture_sample_models
  COMMAND sh -c "mkdir -p '${SCULPT_DIR}' && for m in sphere torus cube; do \"$0\" $m '${SCULPT_DIR}/'$m.glb 48 || exit 1; done"
    $<TARGET_FILE:felt-sample>)
set_tests_properties(sculpture_sample_models PROPERTIES FIXTURES_SETUP sculpture_models LABELS sculpture)

# 6000 roots per layer: 72,000 strands, about 0.8 M vertices per model.
foreach(m sphere torus cube)
  felt_add_run(sculpture_felt_${m} ${SCULPT_DIR}/${m}.glb ${SCULPT_DIR}/${m} --roots 6000 --preview-size 256 --quiet)
  set_tests_properties(sculpture_felt_${m} PROPERTIES FIXTURES_REQUIRED sculpture_models FIXTURES_SETUP sculpture_${m} LABELS sculpture)
  add_test(NAME sculpture_validator_${m}
    COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SCULPT_DIR}/${m}/${m}.glb)
  set_tests_properties(sculpture_validator_${m} PROPERTIES FIXTURES_REQUIRED sculpture_${m} LABELS "sculpture;gltf"
    SKIP_RETURN_CODE 77 TIMEOUT 120)
  add_test(NAME sculpture_three_${m}
    COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_DIR}/${m}/${m}.glb --screenshot ${SCULPT_DIR}/${m}/three.png)
  set_tests_properties(sculpture_three_${m} PROPERTIES FIXTURES_REQUIRED sculpture_${m} LABELS "sculpture;browser"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()

add_test(NAME sculpture_vdb_print
  COMMAND sh -c "command -v vdb_print >/dev/null || { echo 'SKIP: vdb_print not on PATH (libopenvdb-tools)'; exit 77; }
    vdb_print -l '${SCULPT_DIR}/torus/torus.vdb' > '${SCULPT_DIR}/print.txt' || exit 1
    cat '${SCULPT_DIR}/print.txt'
    names=$(grep '^Name:' '${SCULPT_DIR}/print.txt' | tr '\\n' ' ')
    [ \"$names\" = 'Name: density Name: transmittance ' ] || { echo \"grids: $names\"; exit 1; }")
set_tests_properties(sculpture_vdb_print PROPERTIES FIXTURES_REQUIRED sculpture_torus LABELS "sculpture;vdb" SKIP_RETURN_CODE 77)

add_test(NAME sculpture_threads_identical
  COMMAND sh -c "rm -rf '${SCULPT_DIR}/t1' '${SCULPT_DIR}/t2' && mkdir -p '${SCULPT_DIR}/t1' '${SCULPT_DIR}/t2' && \"$0\" '${SCULPT_DIR}/cube.glb' -o '${SCULPT_DIR}/t1' --roots 3000 --threads 1 --quiet && \"$0\" '${SCULPT_DIR}/cube.glb' -o '${SCULPT_DIR}/t2' --roots 3000 --threads 2 --quiet && cmp '${SCULPT_DIR}/t1/cube.glb' '${SCULPT_DIR}/t2/cube.glb' && cmp '${SCULPT_DIR}/t1/cube.vdb' '${SCULPT_DIR}/t2/cube.vdb' && cmp '${SCULPT_DIR}/t1/cube.png' '${SCULPT_DIR}/t2/cube.png'" $<TARGET_FILE:felt>)
set_tests_properties(sculpture_threads_identical PROPERTIES FIXTURES_REQUIRED sculpture_models LABELS sculpture)

# The upright styles on models (issue 14: every style on an image and on a model): moss on the torus, fur on
# the sphere with a height map in UV space (felt-sample halves: the sphere's u < 0.5 flat, the rest rising
# straight up); glTF-Validator and three.js as above (4 upright layers, their own primitives), and the
# same bytes at --threads 1 and 2.
add_test(NAME sculpture_sample_halves
  COMMAND sh -c "mkdir -p '${SCULPT_DIR}' && exec \"$0\" halves '${SCULPT_DIR}/halves.png' 64" $<TARGET_FILE:felt-sample>)
set_tests_properties(sculpture_sample_halves PROPERTIES FIXTURES_SETUP sculpture_halves LABELS sculpture)
foreach(v moss_torus fur_sphere)
  string(REGEX MATCH "^[a-z]+" style ${v})
  string(REGEX REPLACE "^[a-z]+_" "" m ${v})
  set(flags --style ${style})
  if(style STREQUAL "fur")
    list(APPEND flags --map height=${SCULPT_DIR}/halves.png)
  endif()
  felt_add_run(sculpture_felt_${v} ${SCULPT_DIR}/${m}.glb ${SCULPT_DIR}/${v} ${flags} --roots 3000 --preview-size 256 --quiet)
  set_tests_properties(sculpture_felt_${v} PROPERTIES FIXTURES_REQUIRED "sculpture_models;sculpture_halves"
    FIXTURES_SETUP sculpture_${v} LABELS sculpture)
  add_test(NAME sculpture_validator_${v}
    COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SCULPT_DIR}/${v}/${m}.glb)
  set_tests_properties(sculpture_validator_${v} PROPERTIES FIXTURES_REQUIRED sculpture_${v} LABELS "sculpture;gltf"
    SKIP_RETURN_CODE 77 TIMEOUT 120)
  add_test(NAME sculpture_three_${v}
    COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_DIR}/${v}/${m}.glb --screenshot ${SCULPT_DIR}/${v}/three.png)
  set_tests_properties(sculpture_three_${v} PROPERTIES FIXTURES_REQUIRED sculpture_${v} LABELS "sculpture;browser"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
add_test(NAME sculpture_fur_threads_identical
  COMMAND sh -c "rm -rf '${SCULPT_DIR}/f1' '${SCULPT_DIR}/f2' && mkdir -p '${SCULPT_DIR}/f1' '${SCULPT_DIR}/f2' && \"$0\" '${SCULPT_DIR}/sphere.glb' -o '${SCULPT_DIR}/f1' --style fur --map 'height=${SCULPT_DIR}/halves.png' --roots 2000 --threads 1 --quiet && \"$0\" '${SCULPT_DIR}/sphere.glb' -o '${SCULPT_DIR}/f2' --style fur --map 'height=${SCULPT_DIR}/halves.png' --roots 2000 --threads 2 --quiet && cmp '${SCULPT_DIR}/f1/sphere.glb' '${SCULPT_DIR}/f2/sphere.glb' && cmp '${SCULPT_DIR}/f1/sphere.vdb' '${SCULPT_DIR}/f2/sphere.vdb' && cmp '${SCULPT_DIR}/f1/sphere.png' '${SCULPT_DIR}/f2/sphere.png'" $<TARGET_FILE:felt>)
set_tests_properties(sculpture_fur_threads_identical PROPERTIES FIXTURES_REQUIRED "sculpture_models;sculpture_halves" LABELS sculpture)

# --geometry shells on a model (Lengyel et al.'s own case): the torus's shells, offset copies of its surface
# textured in its UV space, over its core. glTF-Validator; three.js from the preview's view (35,25, fitted to
# the report's view_box) against felt's preview, >= 0.95 per channel on 64x64 blocks and, blending in linear
# light, means within 8/255 (the preview at 768 px, about a strand's width a pixel, over the viewer's
# background, sRGB 26); Babylon.js and Godot 3 (the shells and the core counted apart, textures at the
# report's size, blended, double-sided).
set(SCULPT_SHELLS_BG 0.01032,0.01032,0.01032)
felt_add_run(sculpture_felt_shells_torus ${SCULPT_DIR}/torus.glb ${SCULPT_DIR}/shells_torus --geometry shells --roots 6000
  --preview-size 768 --background ${SCULPT_SHELLS_BG} --no-vdb --quiet)
set_tests_properties(sculpture_felt_shells_torus PROPERTIES FIXTURES_REQUIRED sculpture_models FIXTURES_SETUP sculpture_shells_torus
  LABELS "sculpture;shells")
set(SCULPT_SHELLS_GLB ${SCULPT_DIR}/shells_torus/torus.glb)
add_test(NAME sculpture_shells_validator
  COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SCULPT_SHELLS_GLB})
add_test(NAME sculpture_shells_three
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_SHELLS_GLB} --screenshot ${SCULPT_DIR}/shells_torus/three.png)
add_test(NAME sculpture_shells_three_linear
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_SHELLS_GLB} --linear --screenshot ${SCULPT_DIR}/shells_torus/three-linear.png)
add_test(NAME sculpture_shells_babylon
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs ${SCULPT_SHELLS_GLB} --screenshot ${SCULPT_DIR}/shells_torus/babylon.png)
add_test(NAME sculpture_shells_godot
  COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${SCULPT_SHELLS_GLB} --work ${SCULPT_DIR}/shells_torus/godot)
# model-viewer, glTF-Transform and Blender's own importer, judged by tests/js/lib/shells.mjs as on an image's
# shells, the core counted apart against glb.core (opaque, the model's own texture), the shells drawn after
# it bottom to top, each the core moved out by its height in heights_m (every vertex, to 1 um; each box
# holding the one below); the colour: model-viewer's screenshot from the report's view (at a 2 degree
# field of view) against felt's preview where its raster lies on the screen, >= 0.95 per channel on 64x64
# blocks, inside the silhouette too, means within 8/255; glTF-Transform's and Blender's textures the file's
# images exactly.
add_test(NAME sculpture_shells_modelviewer
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/model_viewer_check.mjs ${SCULPT_SHELLS_GLB} --screenshot ${SCULPT_DIR}/shells_torus/model-viewer.png)
add_test(NAME sculpture_shells_gltftransform
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/gltftransform_check.mjs ${SCULPT_SHELLS_GLB})
add_test(NAME sculpture_shells_blender
  COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/blender/blender_facts.py ${SCULPT_SHELLS_GLB})
foreach(t validator three three_linear babylon godot modelviewer gltftransform blender)
  set_tests_properties(sculpture_shells_${t} PROPERTIES FIXTURES_REQUIRED sculpture_shells_torus LABELS "sculpture;shells;clients"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
# --material lit on a sculpture (issue 30): the shells and the core in their wool's own colour, lit, with
# the style's sheen and each shell's relief as its normalTexture; glTF-Validator, and three.js under felt's
# light against felt's preview from the report's view (>= 0.95 per channel on 64x64 blocks; the normal
# maps and the sheen read by three.js: three_check.mjs).
felt_add_run(sculpture_felt_shells_lit ${SCULPT_DIR}/torus.glb ${SCULPT_DIR}/shells_lit --geometry shells --material lit --roots 6000
  --preview-size 768 --background ${SCULPT_SHELLS_BG} --no-vdb --quiet)
set_tests_properties(sculpture_felt_shells_lit PROPERTIES FIXTURES_REQUIRED sculpture_models FIXTURES_SETUP sculpture_shells_lit
  LABELS "sculpture;shells")
add_test(NAME sculpture_shells_lit_validator
  COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SCULPT_DIR}/shells_lit/torus.glb)
add_test(NAME sculpture_shells_lit_three
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_DIR}/shells_lit/torus.glb --min-r 0.95 --screenshot ${SCULPT_DIR}/shells_lit/three.png)
foreach(t validator three)
  set_tests_properties(sculpture_shells_lit_${t} PROPERTIES FIXTURES_REQUIRED sculpture_shells_lit LABELS "sculpture;shells;clients"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
# The same shells, texels and bytes at any thread count (the strands are cut into pieces per chunk of
# fibres, and the chunks joined in order), lit (the relief's render too).
add_test(NAME sculpture_shells_threads_identical
  COMMAND sh -c "rm -rf '${SCULPT_DIR}/st1' '${SCULPT_DIR}/st2' && mkdir -p '${SCULPT_DIR}/st1' '${SCULPT_DIR}/st2' && \"$0\" '${SCULPT_DIR}/torus.glb' -o '${SCULPT_DIR}/st1' --geometry shells --material lit --roots 3000 --no-vdb --no-preview --threads 1 --quiet && \"$0\" '${SCULPT_DIR}/torus.glb' -o '${SCULPT_DIR}/st2' --geometry shells --material lit --roots 3000 --no-vdb --no-preview --threads 2 --quiet && cmp '${SCULPT_DIR}/st1/torus.glb' '${SCULPT_DIR}/st2/torus.glb'" $<TARGET_FILE:felt>)
set_tests_properties(sculpture_shells_threads_identical PROPERTIES FIXTURES_REQUIRED sculpture_models LABELS "sculpture;shells")

# Shells on a model whose UVs overlap: felt-sample mirrored, a sphere whose halves x > 0 and x < 0 share
# their UVs (mirrored), told apart by COLOR_0 (warm and cool), seen from 0,15 (both halves). --shell-uvs
# auto gives the shells an atlas of their own (buildAtlas): three.js from the preview's view against felt's
# preview, >= 0.97 per channel on 64x64 blocks and on the middle (0.3..0.7, both halves) on 16x16; with the
# model's own UVs (--shell-uvs model) each texel holds both halves' felt, and the same check must find it
# (some channel below 0.97: the correlation tells a wrong texture from a right one). glTF-Validator,
# Babylon.js, model-viewer and Godot 3 on the atlas's file; the same bytes at --threads 1 and 2.
add_test(NAME sculpture_mirrored_model
  COMMAND sh -c "mkdir -p '${SCULPT_DIR}' && exec \"$0\" mirrored '${SCULPT_DIR}/mirrored.glb' 48" $<TARGET_FILE:felt-sample>)
set_tests_properties(sculpture_mirrored_model PROPERTIES FIXTURES_SETUP sculpture_mirrored LABELS "sculpture;shells")
foreach(uvs auto model)
  felt_add_run(sculpture_felt_shells_mirrored_${uvs} ${SCULPT_DIR}/mirrored.glb ${SCULPT_DIR}/shells_mirrored_${uvs} --geometry shells
    --shell-uvs ${uvs} --roots 6000 --preview-size 768 --background ${SCULPT_SHELLS_BG} --view 0,15 --no-vdb --quiet)
  set_tests_properties(sculpture_felt_shells_mirrored_${uvs} PROPERTIES FIXTURES_REQUIRED sculpture_mirrored
    FIXTURES_SETUP sculpture_shells_mirrored_${uvs} LABELS "sculpture;shells")
endforeach()
set(SCULPT_MIRRORED_GLB ${SCULPT_DIR}/shells_mirrored_auto/mirrored.glb)
set(SCULPT_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")
add_test(NAME sculpture_shells_mirrored_validator
  COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${SCULPT_MIRRORED_GLB})
add_test(NAME sculpture_shells_mirrored_three
  COMMAND sh -c "${SCULPT_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs ${SCULPT_MIRRORED_GLB}
    --min-r 0.97 --crop 0.3,0.3,0.7,0.7 --screenshot ${SCULPT_DIR}/shells_mirrored_auto/three.png)
add_test(NAME sculpture_shells_mirrored_babylon
  COMMAND sh -c "${SCULPT_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/babylon_check.mjs ${SCULPT_MIRRORED_GLB})
add_test(NAME sculpture_shells_mirrored_modelviewer
  COMMAND sh -c "${SCULPT_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/model_viewer_check.mjs ${SCULPT_MIRRORED_GLB})
add_test(NAME sculpture_shells_mirrored_godot
  COMMAND sh -c "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }; exec python3 \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${SCULPT_MIRRORED_GLB} --work ${SCULPT_DIR}/shells_mirrored_auto/godot)
foreach(t validator three babylon modelviewer godot)
  set_tests_properties(sculpture_shells_mirrored_${t} PROPERTIES FIXTURES_REQUIRED sculpture_shells_mirrored_auto
    LABELS "sculpture;shells;clients" SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
add_test(NAME sculpture_shells_mirrored_model_uvs_three
  COMMAND sh -c "${SCULPT_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SCULPT_DIR}/shells_mirrored_model/mirrored.glb --max-r 0.97 --crop 0.3,0.3,0.7,0.7 --screenshot ${SCULPT_DIR}/shells_mirrored_model/three.png)
set_tests_properties(sculpture_shells_mirrored_model_uvs_three PROPERTIES FIXTURES_REQUIRED sculpture_shells_mirrored_model
  LABELS "sculpture;shells;clients" SKIP_RETURN_CODE 77 TIMEOUT 300)
# A small detail on mirrored UVs near the outline (issue 25 goal 3, the duck's eye): felt-sample eyes, a
# sphere whose halves share one texture with one 9 mm eye (black pupil, white ring), so it has an eye on
# each side; from 20,10 one lies about 70 degrees from the view, near the left outline. three.js against
# felt's preview: >= 0.994 per channel on the whole view (measured 0.9965, 0.9965, 0.9961) and >= 0.97 on
# a crop around that eye and the outline beside it (0.9854, 0.9843, 0.9964). Shells at their group's mean
# height (before they stood at its band's top) measured 0.9921, 0.9926, 0.9888 whole and 0.9653, 0.9645,
# 0.9786 on the crop: both checks fail there.
add_test(NAME sculpture_eyes_model
  COMMAND sh -c "mkdir -p '${SCULPT_DIR}' && exec \"$0\" eyes '${SCULPT_DIR}/eyes.glb' 64" $<TARGET_FILE:felt-sample>)
set_tests_properties(sculpture_eyes_model PROPERTIES FIXTURES_SETUP sculpture_eyes LABELS "sculpture;shells")
felt_add_run(sculpture_felt_shells_eyes ${SCULPT_DIR}/eyes.glb ${SCULPT_DIR}/shells_eyes --geometry shells
  --preview-size 768 --background ${SCULPT_SHELLS_BG} --view 20,10 --no-vdb --quiet)
set_tests_properties(sculpture_felt_shells_eyes PROPERTIES FIXTURES_REQUIRED sculpture_eyes
  FIXTURES_SETUP sculpture_shells_eyes LABELS "sculpture;shells")
add_test(NAME sculpture_shells_eyes_three
  COMMAND sh -c "${SCULPT_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${SCULPT_DIR}/shells_eyes/eyes.glb --min-r 0.994 --crop 0.09,0.34,0.25,0.50 --crop-min-r 0.97 --screenshot ${SCULPT_DIR}/shells_eyes/three.png)
set_tests_properties(sculpture_shells_eyes_three PROPERTIES FIXTURES_REQUIRED sculpture_shells_eyes
  LABELS "sculpture;shells;clients" SKIP_RETURN_CODE 77 TIMEOUT 300)
add_test(NAME sculpture_shells_mirrored_threads_identical
  COMMAND sh -c "rm -rf '${SCULPT_DIR}/sm1' '${SCULPT_DIR}/sm2' && mkdir -p '${SCULPT_DIR}/sm1' '${SCULPT_DIR}/sm2' && \"$0\" '${SCULPT_DIR}/mirrored.glb' -o '${SCULPT_DIR}/sm1' --geometry shells --roots 3000 --no-vdb --no-preview --threads 1 --quiet && \"$0\" '${SCULPT_DIR}/mirrored.glb' -o '${SCULPT_DIR}/sm2' --geometry shells --roots 3000 --no-vdb --no-preview --threads 2 --quiet && cmp '${SCULPT_DIR}/sm1/mirrored.glb' '${SCULPT_DIR}/sm2/mirrored.glb'" $<TARGET_FILE:felt>)
set_tests_properties(sculpture_shells_mirrored_threads_identical PROPERTIES FIXTURES_REQUIRED sculpture_mirrored LABELS "sculpture;shells")
