# The client table at real size (label realsize): a 256x256 `felt-sample photo` (the paper's input size)
# and a textured `felt-sample torus` at felt's default density, each in its default output and as shells
# (--target engine), opened by every client the README's table names: glTF-Validator, three.js (its
# render from the preview's view against felt's preview), model-viewer, Babylon.js, glTF-Transform, Godot 3,
# vdb_print and nanovdb_validate. Each check prints its file's size and load time (the table's columns).
# The default suite stays fast without it:
#   ctest --test-dir build -L realsize           (the real-size run, as .ci/run does)
#   ctest --test-dir build -LE realsize          (everything else)
set(RS_DIR ${CMAKE_CURRENT_BINARY_DIR}/realsize)
set(RS_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")
set(RS_NEED_PYTHON "command -v python3 >/dev/null || { echo 'SKIP: python3 not on PATH (scripts/setup --test)'; exit 77; }")

add_test(NAME realsize_inputs
  COMMAND sh -c "mkdir -p '${RS_DIR}' && \"$0\" photo '${RS_DIR}/photo256.png' 256 && exec \"$0\" torus '${RS_DIR}/torus.glb'"
    $<TARGET_FILE:felt-sample>)
set_tests_properties(realsize_inputs PROPERTIES FIXTURES_SETUP rs_inputs LABELS realsize)

# The four outputs: the photo's default (Draco lines, the .vdb and its NanoVDB copy), the photo's shells
# for engines, the torus's default and its shells.
felt_add_run(realsize_felt_photo ${RS_DIR}/photo256.png ${RS_DIR}/photo --nanovdb --quiet)
felt_add_run(realsize_felt_photo_engine ${RS_DIR}/photo256.png ${RS_DIR}/photo_engine --target engine --no-vdb --quiet)
felt_add_run(realsize_felt_torus ${RS_DIR}/torus.glb ${RS_DIR}/torus --quiet)
felt_add_run(realsize_felt_torus_engine ${RS_DIR}/torus.glb ${RS_DIR}/torus_engine --target engine --no-vdb --quiet)
foreach(run photo photo_engine torus torus_engine)
  set_tests_properties(realsize_felt_${run} PROPERTIES FIXTURES_REQUIRED rs_inputs FIXTURES_SETUP rs_${run} LABELS realsize TIMEOUT 600)
endforeach()

# realsize_client(NAME RUN TIMEOUT KIND SCRIPT ARGS...): a client test on run RUN's output, SCRIPT run by node
# (KIND node), by node once glTF-Validator is installed (validator) or by python3 (python); each skips (77)
# naming what is missing.
function(realsize_client name run timeout kind script)
  if(kind STREQUAL "python")
    set(need "${RS_NEED_PYTHON}")
    set(exe python3)
  else()
    set(need "${RS_NEED_NODE}")
    set(exe node)
    if(kind STREQUAL "validator")
      string(APPEND need "; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltf-validator' ] || { echo 'SKIP: node_modules/gltf-validator missing (scripts/setup --test)'; exit 77; }")
    endif()
  endif()
  add_test(NAME realsize_${name} COMMAND sh -c "${need}; exec ${exe} \"$0\" \"$@\"" ${script} ${ARGN})
  set_tests_properties(realsize_${name} PROPERTIES FIXTURES_REQUIRED rs_${run} LABELS "realsize;clients"
    SKIP_RETURN_CODE 77 TIMEOUT ${timeout})
endfunction()
set(JS ${PROJECT_SOURCE_DIR}/tests/js)

foreach(run photo photo_engine torus torus_engine)
  string(REGEX MATCH "^[a-z]+[0-9]*" stem ${run})
  if(stem STREQUAL "photo")
    set(stem photo256)
  endif()
  set(glb ${RS_DIR}/${run}/${stem}.glb)
  realsize_client(validator_${run} ${run} 300 validator ${JS}/validate.mjs ${glb})
  # three.js: the counts against the report, and its render from the preview's view against the preview.
  realsize_client(three_${run} ${run} 600 node ${JS}/three_check.mjs ${glb} --timeout 500 --compare-preview 0.9
    --screenshot ${RS_DIR}/${run}/three.png)
  realsize_client(modelviewer_${run} ${run} 600 node ${JS}/model_viewer_check.mjs ${glb} --timeout 500 --screenshot ${RS_DIR}/${run}/model-viewer.png)
  realsize_client(gltftransform_${run} ${run} 300 node ${JS}/gltftransform_check.mjs ${glb})
endforeach()
# Engines take the shells: Babylon.js and Godot 3 (which draw no Draco lines and no compressed file).
foreach(run photo_engine torus_engine)
  string(REGEX MATCH "^[a-z]+" stem ${run})
  if(stem STREQUAL "photo")
    set(stem photo256)
  endif()
  set(glb ${RS_DIR}/${run}/${stem}.glb)
  realsize_client(babylon_${run} ${run} 300 node ${JS}/babylon_check.mjs ${glb} --timeout 250 --screenshot ${RS_DIR}/${run}/babylon.png)
  realsize_client(godot_${run} ${run} 600 python ${PROJECT_SOURCE_DIR}/tests/godot/godot_check.py ${glb} --work ${RS_DIR}/${run}/godot)
endforeach()

# The volume: both grids listed by vdb_print, and NanoVDB's own validator passes both.
add_test(NAME realsize_vdb_print COMMAND sh -c "command -v vdb_print >/dev/null || { echo 'SKIP: vdb_print not on PATH (libopenvdb-tools)'; exit 77; }
    ls -l '${RS_DIR}/photo/photo256.vdb'
    vdb_print -l '${RS_DIR}/photo/photo256.vdb' > '${RS_DIR}/photo/print.txt' || exit 1
    cat '${RS_DIR}/photo/print.txt'
    names=$(grep '^Name:' '${RS_DIR}/photo/print.txt' | tr '\\n' ' ')
    [ \"$names\" = 'Name: density Name: transmittance ' ] || { echo \"grids: $names\"; exit 1; }")
add_test(NAME realsize_nanovdb_validate COMMAND sh -c "command -v nanovdb_validate >/dev/null || { echo 'SKIP: nanovdb_validate not on PATH (apt-get install libnanovdb-tools)'; exit 77; }
    ls -l '${RS_DIR}/photo/photo256.nvdb'
    nanovdb_validate -v '${RS_DIR}/photo/photo256.nvdb' > '${RS_DIR}/photo/validate.txt' 2>&1; rc=$?
    cat '${RS_DIR}/photo/validate.txt'
    [ $rc -eq 0 ] || { echo \"nanovdb_validate exited $rc\"; exit 1; }
    got=$(grep '^Grid named' '${RS_DIR}/photo/validate.txt' | tr '\\n' '|')
    [ \"$got\" = 'Grid named \"density\": passed|Grid named \"transmittance\": passed|' ] || { echo \"expected both grids to pass, got: $got\"; exit 1; }")
foreach(t vdb_print nanovdb_validate)
  set_tests_properties(realsize_${t} PROPERTIES FIXTURES_REQUIRED rs_photo LABELS "realsize;vdb" SKIP_RETURN_CODE 77 TIMEOUT 120)
endforeach()
