# NanoVDB export, whole tool: felt --nanovdb writes <stem>.nvdb beside the .vdb for a 32x32 sample, and
# NanoVDB's own nanovdb_validate (Debian libnanovdb-tools) passes both grids, density then transmittance,
# against their full checksums; --threads 1 and 2 give the same bytes. (nanovdb_test.cpp reads the .nvdb
# back and compares every voxel with the .vdb.)
#   ctest --test-dir build-<you> -L nanovdb
# nanovdb_validate exits 0 even when a grid fails, so the test reads its per-grid lines. It exits 77
# (skipped, reason printed) when nanovdb_validate is missing: scripts/setup --test installs it.

set(NANOVDB_DIR ${CMAKE_CURRENT_BINARY_DIR}/nanovdb)

add_test(NAME nanovdb_sample_image
  COMMAND sh -c "mkdir -p '${NANOVDB_DIR}' && exec \"$0\" photo '${NANOVDB_DIR}/photo32.png' 32" $<TARGET_FILE:felt-sample>)
set_tests_properties(nanovdb_sample_image PROPERTIES FIXTURES_SETUP nanovdb_image LABELS nanovdb)

foreach(threads 1 2)
  felt_add_run(nanovdb_felt_t${threads} ${NANOVDB_DIR}/photo32.png ${NANOVDB_DIR}/t${threads}
    --nanovdb --no-glb --no-preview --quiet --threads ${threads})
  set_tests_properties(nanovdb_felt_t${threads} PROPERTIES
    FIXTURES_REQUIRED nanovdb_image FIXTURES_SETUP nanovdb_file LABELS nanovdb)
endforeach()

add_test(NAME nanovdb_validate
  COMMAND sh -c "command -v nanovdb_validate >/dev/null || { echo 'SKIP: nanovdb_validate not on PATH (apt-get install libnanovdb-tools)'; exit 77; }
    nanovdb_validate -v '${NANOVDB_DIR}/t2/photo32.nvdb' > '${NANOVDB_DIR}/validate.txt' 2>&1; rc=$?
    cat '${NANOVDB_DIR}/validate.txt'
    [ $rc -eq 0 ] || { echo \"nanovdb_validate exited $rc\"; exit 1; }
    got=$(grep '^Grid named' '${NANOVDB_DIR}/validate.txt' | tr '\\n' '|')
    [ \"$got\" = 'Grid named \"density\": passed|Grid named \"transmittance\": passed|' ] || { echo \"expected both grids to pass, got: $got\"; exit 1; }")
set_tests_properties(nanovdb_validate PROPERTIES FIXTURES_REQUIRED nanovdb_file LABELS nanovdb SKIP_RETURN_CODE 77 TIMEOUT 60)

add_test(NAME nanovdb_threads_identical
  COMMAND cmp ${NANOVDB_DIR}/t1/photo32.nvdb ${NANOVDB_DIR}/t2/photo32.nvdb)
set_tests_properties(nanovdb_threads_identical PROPERTIES FIXTURES_REQUIRED nanovdb_file LABELS nanovdb)
