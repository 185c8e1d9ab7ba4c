# Real clients on felt's output: the web viewer (three.js in headless Debian Chromium) for every
# --compress mode and for ribbons, and Blender on --compress none output.
#   ctest --test-dir build-<you> -L browser     (or -L blender)
# The client tests exit 77 (reported as skipped, with the reason in the output) when Chromium,
# node_modules or Blender is missing: install them with scripts/setup --test (Blender: apt-get install
# blender python3-numpy).
# felt runs with --no-vdb for the three.js tests: the viewer shows only the .glb.

set(VIEWER_DIR ${CMAKE_CURRENT_BINARY_DIR}/viewer)
set(VIEWER_SKIP 77)
# Test-time checks, so installing a client later needs no reconfigure.
set(VIEWER_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit ${VIEWER_SKIP}; }")

add_test(NAME viewer_sample_image
  COMMAND sh -c "mkdir -p '${VIEWER_DIR}' && '$<TARGET_FILE:felt-sample>' photo '${VIEWER_DIR}/photo32.png' 32 && '$<TARGET_FILE:felt-sample>' photo '${VIEWER_DIR}/photo16.png' 16 && '$<TARGET_FILE:felt-sample>' halves '${VIEWER_DIR}/halves.png' 32")
set_tests_properties(viewer_sample_image PROPERTIES FIXTURES_SETUP viewer_image LABELS "browser;blender")

# 32x32 input: 12 layers x 1024 strands x 11 vertices = 135168 vertices, 0.7-2.7 MB per .glb. moss and fur:
# 4 upright layers more, their own primitives ("layer NN upright"); moss_map: moss on the right half only
# (a layers map: 12 layers on the left, 16 on the right); opacity_map: the paper's felt with strand alpha 0.2
# on the left, 0.8 on the right (every layer's alpha then spans the map's range); layers_map: 3 layers on
# the left, 5 on the right, so 7 of the 12 layers grow nothing and are not written (the report's "grown").
# hat, loose, silk, mohair: the other styles, as the CLI writes them (Draco lines).
foreach(mode draco meshopt none ribbons moss fur moss_map opacity_map layers_map hat loose silk mohair)
  if(mode STREQUAL "ribbons")
    set(flags --geometry ribbons)
  elseif(mode MATCHES "^(moss|fur|hat|loose|silk|mohair)$")
    set(flags --style ${mode})
  elseif(mode STREQUAL "moss_map")
    set(flags --style moss --map layers=${VIEWER_DIR}/halves.png:12:16)
  elseif(mode STREQUAL "layers_map")
    set(flags --map layers=${VIEWER_DIR}/halves.png:3:5)
  elseif(mode STREQUAL "opacity_map")
    set(flags --style paper --map opacity=${VIEWER_DIR}/halves.png:0.2:0.8)
  else()
    set(flags --compress ${mode})
  endif()
  set(out ${VIEWER_DIR}/${mode})
  felt_add_run(viewer_felt_${mode} ${VIEWER_DIR}/photo32.png ${out} ${flags} --no-vdb --quiet)
  set_tests_properties(viewer_felt_${mode} PROPERTIES
    FIXTURES_REQUIRED viewer_image FIXTURES_SETUP viewer_glb_${mode} LABELS browser)

  add_test(NAME viewer_three_${mode}
    COMMAND sh -c "${VIEWER_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
      ${out}/photo32.glb --screenshot ${out}/three.png)
  set_tests_properties(viewer_three_${mode} PROPERTIES
    FIXTURES_REQUIRED viewer_glb_${mode} LABELS browser SKIP_RETURN_CODE ${VIEWER_SKIP} TIMEOUT 300)
endforeach()

# The committed sample (viewer_samples/make-samples --committed) still loads and matches its report.
add_test(NAME viewer_three_committed_sample
  COMMAND sh -c "${VIEWER_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${PROJECT_SOURCE_DIR}/viewer_samples/samples/sample.glb --screenshot ${VIEWER_DIR}/committed_sample.png)
set_tests_properties(viewer_three_committed_sample PROPERTIES LABELS browser SKIP_RETURN_CODE ${VIEWER_SKIP} TIMEOUT 300)

# Blender 3.4 (Debian 12): --compress none only (no Draco library, no meshopt); lines become tubes, the
# .vdb is overlaid (the script fails unless the volume's front silhouette matches the fibers').
set(bl ${VIEWER_DIR}/blender)
felt_add_run(viewer_felt_blender ${VIEWER_DIR}/photo16.png ${bl} --compress none --quiet)
set_tests_properties(viewer_felt_blender PROPERTIES
  FIXTURES_REQUIRED viewer_image FIXTURES_SETUP viewer_glb_blender LABELS blender)
add_test(NAME viewer_blender
  COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit ${VIEWER_SKIP}; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
    ${PROJECT_SOURCE_DIR}/scripts/blender_felt.py ${bl}/photo16.glb ${bl}/photo16.vdb ${bl}/blender.png --samples 8 --size 320)
set_tests_properties(viewer_blender PROPERTIES
  FIXTURES_REQUIRED viewer_glb_blender LABELS blender SKIP_RETURN_CODE ${VIEWER_SKIP} TIMEOUT 600)
