# Blender at real size: scripts/blender_felt.py on a 256x256 photo's felt and a sculpture's, every layer cut
# into several glTF primitives (felt's chunks of ExportSettings::chunkVertices vertices), judged by
# tests/blender/realsize_check.py: the imported vertices are the report's, a sample of the colours the
# file's COLOR_0 (traced primitive by primitive), and the render from felt's view correlates with felt's
# preview (r >= 0.9 per channel on 64x64 blocks).
#   ctest --test-dir build-<you> -L realsize        (the default suite: ctest -LE realsize)
# Real-size work only under the label realsize: each Blender run takes about 4 minutes and 4.5 GB here.
# Skipped, with the reason, when blender is not on PATH (apt-get install blender python3-numpy).

set(REALSIZE_BL_DIR ${CMAKE_CURRENT_BINARY_DIR}/realsize_blender)
add_test(NAME realsize_blender_inputs
  COMMAND sh -c "mkdir -p '${REALSIZE_BL_DIR}' && \"$0\" photo '${REALSIZE_BL_DIR}/photo256.png' 256 && \"$0\" torus '${REALSIZE_BL_DIR}/torus.glb'"
    $<TARGET_FILE:felt-sample>)
set_tests_properties(realsize_blender_inputs PROPERTIES FIXTURES_SETUP realsize_blender_inputs LABELS realsize)

# The photo: 12 layers, 8.65 M vertices in 72 LINES primitives. The torus (felt-sample's default 64
# segments, default roots): about 9 M vertices in 72 primitives, and the core.
foreach(case photo256 torus)
  if(case STREQUAL "torus")
    set(input ${REALSIZE_BL_DIR}/torus.glb)
  else()
    set(input ${REALSIZE_BL_DIR}/photo256.png)
  endif()
  felt_add_run(realsize_felt_blender_${case} ${input} ${REALSIZE_BL_DIR}/${case} --compress none --no-vdb --quiet)
  set_tests_properties(realsize_felt_blender_${case} PROPERTIES
    FIXTURES_REQUIRED realsize_blender_inputs FIXTURES_SETUP realsize_blender_${case} LABELS realsize)
  add_test(NAME realsize_blender_${case}
    COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/blender/realsize_check.py ${REALSIZE_BL_DIR}/${case}/${case}.glb
      ${REALSIZE_BL_DIR}/${case}/blender.png --samples 4 --size 384)
  # One at a time: two real-size Blender runs at once would take 9 GB.
  set_tests_properties(realsize_blender_${case} PROPERTIES FIXTURES_REQUIRED realsize_blender_${case}
    LABELS realsize SKIP_RETURN_CODE 77 TIMEOUT 1800 RESOURCE_LOCK realsize_blender)
endforeach()
