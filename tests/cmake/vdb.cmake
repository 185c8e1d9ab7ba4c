# OpenVDB export, whole tool: felt writes <stem>.vdb for a 64x64 sample and OpenVDB's own command-line
# tools open it: vdb_print lists the 'density' grid (a fog volume) then 'transmittance', and vdb_render
# ray-marches 'density' headless into a picture that shows the felt (lit pixels in the middle, dark
# background around it). felt runs with --no-glb --no-preview: only the .vdb is under test here.
#   ctest --test-dir build-<you> -L vdb
# The tool tests exit 77 (skipped, reason printed) when vdb_print / vdb_render are missing: they come with
# Debian's libopenvdb-tools (scripts/setup).

set(VDB_DIR ${CMAKE_CURRENT_BINARY_DIR}/vdb)
set(VDB_FILE ${VDB_DIR}/out/photo64.vdb)

add_test(NAME vdb_sample_image
  COMMAND sh -c "mkdir -p '${VDB_DIR}' && exec \"$0\" photo '${VDB_DIR}/photo64.png' 64" $<TARGET_FILE:felt-sample>)
set_tests_properties(vdb_sample_image PROPERTIES FIXTURES_SETUP vdb_image LABELS vdb)

felt_add_run(vdb_felt ${VDB_DIR}/photo64.png ${VDB_DIR}/out --no-glb --no-preview --quiet)
set_tests_properties(vdb_felt PROPERTIES FIXTURES_REQUIRED vdb_image FIXTURES_SETUP vdb_file LABELS vdb)

# vdb_print -l: both grids by name, density first and classed as a fog volume.
add_test(NAME vdb_print_lists_grids
  COMMAND sh -c "command -v vdb_print >/dev/null || { echo 'SKIP: vdb_print not on PATH (libopenvdb-tools)'; exit 77; }
    vdb_print -l '${VDB_FILE}' > '${VDB_DIR}/print.txt' || exit 1
    cat '${VDB_DIR}/print.txt'
    names=$(grep '^Name:' '${VDB_DIR}/print.txt' | tr '\\n' ' ')
    [ \"$names\" = 'Name: density Name: transmittance ' ] || { echo \"grids: $names\"; exit 1; }
    grep -q 'class: fog volume' '${VDB_DIR}/print.txt' || { echo 'no fog volume'; exit 1; }")
set_tests_properties(vdb_print_lists_grids PROPERTIES FIXTURES_REQUIRED vdb_file LABELS vdb SKIP_RETURN_CODE 77)

# vdb_render: the felt is ~0.3 m square, centred on the origin in the XY plane, facing +Z. A camera 0.5 m
# in front (44.8 degree field: a ~0.41 m frame) sees all of it with dark margins. The raking light is
# felt's default. The picture must be neither empty nor all lit: between 5% and 95% of its bytes non-zero.
# The output is named relative to VDB_DIR: vdb_render 10 mangles an output path with a '.' in a folder
# name (given /tmp/a.b/render.ppm it writes /tmp/a.b/render, without the extension).
add_test(NAME vdb_render_density
  COMMAND sh -c "command -v vdb_render >/dev/null || { echo 'SKIP: vdb_render not on PATH (libopenvdb-tools)'; exit 77; }
    cd '${VDB_DIR}' || exit 1
    rm -f render.ppm
    vdb_render '${VDB_FILE}' render.ppm -name density -res 256x256 -translate 0,0,0.5 -lookat 0,0,0 -up 0,1,0 -light -0.5,0.6,0.6,1,1,1 -scatter 2,2,2 -absorb 0.5,0.5,0.5 || exit 1
    [ -s '${VDB_DIR}/render.ppm' ] || { echo 'no image'; exit 1; }
    total=$(tail -c 196608 '${VDB_DIR}/render.ppm' | wc -c)
    lit=$(tail -c 196608 '${VDB_DIR}/render.ppm' | tr -d '\\000' | wc -c)
    echo \"render.ppm: $lit of $total bytes non-zero\"
    [ \"$total\" -eq 196608 ] && [ \"$lit\" -gt 9830 ] && [ \"$lit\" -lt 186777 ]")
set_tests_properties(vdb_render_density PROPERTIES FIXTURES_REQUIRED vdb_file LABELS vdb SKIP_RETURN_CODE 77 TIMEOUT 120)
