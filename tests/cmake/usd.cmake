# USD export, whole tool: felt --usd writes <stem>.usda (exporters/usd.cpp), and TinyUSDZ, a USD reader
# that is not felt's (npm tinyusdz in tests/js/usd/, WebAssembly), reads it back: tests/js/usd_check.mjs
# compares its curves (counts, points, widths, colours, opacities), its core mesh and texture files and its
# Volume's fields with the --compress none .glb of the same run and felt's report. On a 24 x 24 sample
# (lines; ribbons, whose pairs give the width; the picture style's base as a textured quad) and a
# felt-sample torus (a sculpture: its core and texture); the same bytes at --threads 1 and 2; a .usda path
# that is a directory. (usd_test.cpp parses the .usda's counts back without any USD library, and holds the
# other error cases.)
#   ctest --test-dir build-<you> -L usd
# A check exits 77 (skipped, reason printed) without node or tinyusdz: scripts/setup --test installs them.

set(USD_DIR ${CMAKE_CURRENT_BINARY_DIR}/usd)
set(USD_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")

add_test(NAME usd_sample_inputs
  COMMAND sh -c "mkdir -p '${USD_DIR}' && \"$0\" photo '${USD_DIR}/photo24.png' 24 && exec \"$0\" torus '${USD_DIR}/torus.glb' 32"
    $<TARGET_FILE:felt-sample>)
set_tests_properties(usd_sample_inputs PROPERTIES FIXTURES_SETUP usd_inputs LABELS usd)

# run: its folder; then its input and felt's options.
set(USD_RUNS lines ribbons base torus)
set(USD_lines ${USD_DIR}/photo24.png --compress none)
set(USD_ribbons ${USD_DIR}/photo24.png --compress none --geometry ribbons --no-vdb)
set(USD_base ${USD_DIR}/photo24.png --compress none --base-quad --no-vdb)
set(USD_torus ${USD_DIR}/torus.glb --compress none --roots 3000 --preview-size 128)
foreach(run ${USD_RUNS})
  list(GET USD_${run} 0 input)
  list(SUBLIST USD_${run} 1 -1 flags)
  felt_add_run(usd_felt_${run} ${input} ${USD_DIR}/${run} ${flags} --usd --quiet)
  set_tests_properties(usd_felt_${run} PROPERTIES FIXTURES_REQUIRED usd_inputs FIXTURES_SETUP usd_${run} LABELS usd)
  get_filename_component(stem ${input} NAME_WE)
  add_test(NAME usd_tinyusdz_${run}
    COMMAND sh -c "${USD_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/usd_check.mjs
      ${USD_DIR}/${run}/${stem}.usda --glb ${USD_DIR}/${run}/${stem}.glb)
  set_tests_properties(usd_tinyusdz_${run} PROPERTIES FIXTURES_REQUIRED usd_${run} LABELS usd SKIP_RETURN_CODE 77 TIMEOUT 120)
endforeach()

foreach(threads 1 2)
  felt_add_run(usd_felt_t${threads} ${USD_DIR}/photo24.png ${USD_DIR}/t${threads} --usd --no-glb --no-preview --quiet --threads ${threads})
  set_tests_properties(usd_felt_t${threads} PROPERTIES FIXTURES_REQUIRED usd_inputs FIXTURES_SETUP usd_threads LABELS usd)
endforeach()
add_test(NAME usd_threads_identical COMMAND cmp ${USD_DIR}/t1/photo24.usda ${USD_DIR}/t2/photo24.usda)
set_tests_properties(usd_threads_identical PROPERTIES FIXTURES_REQUIRED usd_threads LABELS usd)

# <stem>.usda is a directory: exit 4, one error line naming it, and nothing beside the directory.
add_test(NAME usd_error_directory
  COMMAND sh -c "rm -rf '${USD_DIR}/err' && mkdir -p '${USD_DIR}/err/photo24.usda' || exit 1
    \"$0\" '${USD_DIR}/photo24.png' -o '${USD_DIR}/err' --usd --quiet 2> '${USD_DIR}/err.txt'; rc=$?; cat '${USD_DIR}/err.txt'
    [ $rc -eq 4 ] || { echo \"expected exit 4, got $rc\"; exit 1; }
    [ $(wc -l < '${USD_DIR}/err.txt') -eq 1 ] && grep -q '^felt: error: .*photo24[.]usda.*is a directory' '${USD_DIR}/err.txt' ||
      { echo 'expected one felt: error: line naming photo24.usda as a directory'; exit 1; }
    [ $(ls -A '${USD_DIR}/err' | wc -l) -eq 1 ] || { ls -A '${USD_DIR}/err'; echo 'a file was written'; exit 1; }"
    $<TARGET_FILE:felt>)
set_tests_properties(usd_error_directory PROPERTIES FIXTURES_REQUIRED usd_inputs LABELS usd)
