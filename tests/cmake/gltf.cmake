# glTF export, whole tool: felt writes a .glb for every --compress mode and for ribbons, and Khronos
# glTF-Validator (npm gltf-validator, via tests/js/validate.mjs) must report 0 errors for each; its
# warnings and infos are printed. (The validator does not decode Draco or meshopt payloads: the unit
# tests in gltf_test.cpp decode those with Draco's and meshopt's own decoders.)
#   ctest --test-dir build-<you> -L gltf
# The validator tests exit 77 (skipped, reason printed) when node or node_modules/gltf-validator is missing:
# scripts/setup --test installs them. felt runs with --no-vdb: the .vdb is not under test here.

set(GLTF_DIR ${CMAKE_CURRENT_BINARY_DIR}/gltf)
set(GLTF_NEED_VALIDATOR "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltf-validator' ] || { echo 'SKIP: node_modules/gltf-validator missing (scripts/setup --test)'; exit 77; }")

add_test(NAME gltf_sample_image
  COMMAND sh -c "mkdir -p '${GLTF_DIR}' && exec \"$0\" photo '${GLTF_DIR}/photo24.png' 24" $<TARGET_FILE:felt-sample>)
set_tests_properties(gltf_sample_image PROPERTIES FIXTURES_SETUP gltf_image LABELS gltf)

# 24x24 input: 12 layers x 576 strands x 11 vertices grown, the bottom 8 written as the base quad. The files are clients.cmake's (one
# felt run per mode feeds glTF-Validator and every client: clients_felt_<mode>).
foreach(mode ${CLIENTS_MODES})
  add_test(NAME gltf_validator_${mode}
    COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${CLIENTS_DIR}/${mode}/photo24.glb)
  set_tests_properties(gltf_validator_${mode} PROPERTIES
    FIXTURES_REQUIRED clients_glb_${mode} LABELS gltf SKIP_RETURN_CODE 77 TIMEOUT 120)
endforeach()

# Same seed, --threads 1 and 2: byte-identical .glb (draco, the mode with parallel encoding).
add_test(NAME gltf_threads_identical
  COMMAND sh -c "rm -rf '${GLTF_DIR}/t1' '${GLTF_DIR}/t2' && mkdir -p '${GLTF_DIR}/t1' '${GLTF_DIR}/t2' && \"$0\" '${GLTF_DIR}/photo24.png' -o '${GLTF_DIR}/t1' --threads 1 --no-vdb --quiet && \"$0\" '${GLTF_DIR}/photo24.png' -o '${GLTF_DIR}/t2' --threads 2 --no-vdb --quiet && cmp '${GLTF_DIR}/t1/photo24.glb' '${GLTF_DIR}/t2/photo24.glb'" $<TARGET_FILE:felt>)
set_tests_properties(gltf_threads_identical PROPERTIES FIXTURES_REQUIRED gltf_image LABELS gltf)

# Meshopt ribbons within 5% of `gltfpack -c` on the same geometry (issue 12; tests/js/gltfpack_size.mjs):
# gltfpack (npm, pinned in package.json) packs felt's plain ribbons of a 64x64 photo, felt's meshopt
# ribbons of the same run must be at most 1.05 times its size. Skipped (77) without gltfpack.
set(GLTF_NEED_GLTFPACK "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; [ -d '${PROJECT_SOURCE_DIR}/node_modules/gltfpack' ] || { echo 'SKIP: node_modules/gltfpack missing (scripts/setup --test)'; exit 77; }")
add_test(NAME gltf_sample_image64
  COMMAND sh -c "mkdir -p '${GLTF_DIR}' && exec \"$0\" photo '${GLTF_DIR}/photo64.png' 64" $<TARGET_FILE:felt-sample>)
set_tests_properties(gltf_sample_image64 PROPERTIES FIXTURES_SETUP gltf_image64 LABELS gltf)
foreach(compress none meshopt)
  felt_add_run(gltf_felt_gltfpack_${compress} ${GLTF_DIR}/photo64.png ${GLTF_DIR}/gltfpack_${compress}
    --compress ${compress} --geometry ribbons --colors u8 --no-vdb --no-preview --quiet)
  set_tests_properties(gltf_felt_gltfpack_${compress} PROPERTIES
    FIXTURES_REQUIRED gltf_image64 FIXTURES_SETUP gltf_gltfpack_${compress} LABELS gltf)
endforeach()
add_test(NAME gltf_gltfpack_meshopt_ribbons
  COMMAND sh -c "${GLTF_NEED_GLTFPACK}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/gltfpack_size.mjs
    ${GLTF_DIR}/gltfpack_none/photo64.glb ${GLTF_DIR}/gltfpack_meshopt/photo64.glb --ratio 1.05)
set_tests_properties(gltf_gltfpack_meshopt_ribbons PROPERTIES
  FIXTURES_REQUIRED "gltf_gltfpack_none;gltf_gltfpack_meshopt" LABELS gltf SKIP_RETURN_CODE 77 TIMEOUT 180)

# Layers of several primitives: a 128x128 input's layers (16,384 strands, 180,224 vertices) pass the 2^17
# fibre vertices a primitive holds (ExportSettings::chunkVertices), so each layer's mesh is two Draco
# primitives, as every layer at the paper's size is six. The default file (Draco lines) must still pass
# glTF-Validator, and the clients that decode Draco must build every primitive with the report's counts:
# three.js (tests/js/three_check.mjs: one LineSegments per primitive) and glTF-Transform.
add_test(NAME gltf_chunked_sample_image
  COMMAND sh -c "mkdir -p '${GLTF_DIR}' && exec \"$0\" photo '${GLTF_DIR}/photo128.png' 128" $<TARGET_FILE:felt-sample>)
set_tests_properties(gltf_chunked_sample_image PROPERTIES FIXTURES_SETUP gltf_chunked_image LABELS gltf)
# Every strand kept (--keep-hidden --simplify 0): the default .glb leaves out the hidden lower strands,
# so its lower layers hold fewer than 2^17 vertices; here every layer holds all 180,224.
felt_add_run(gltf_felt_chunked ${GLTF_DIR}/photo128.png ${GLTF_DIR}/chunked --keep-hidden --simplify 0 --no-vdb --quiet)
set_tests_properties(gltf_felt_chunked PROPERTIES FIXTURES_REQUIRED gltf_chunked_image FIXTURES_SETUP gltf_glb_chunked LABELS gltf)
# The report says two primitives a layer: 24.
add_test(NAME gltf_chunked_two_primitives_a_layer
  COMMAND sh -c "grep -q '\"primitives\": 24,' '${GLTF_DIR}/chunked/photo128.json' || { grep primitives '${GLTF_DIR}/chunked/photo128.json'; exit 1; }")
set_tests_properties(gltf_chunked_two_primitives_a_layer PROPERTIES FIXTURES_REQUIRED gltf_glb_chunked LABELS gltf)
add_test(NAME gltf_validator_chunked
  COMMAND sh -c "${GLTF_NEED_VALIDATOR}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/validate.mjs ${GLTF_DIR}/chunked/photo128.glb)
set_tests_properties(gltf_validator_chunked PROPERTIES FIXTURES_REQUIRED gltf_glb_chunked LABELS gltf SKIP_RETURN_CODE 77 TIMEOUT 120)
set(GLTF_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")
add_test(NAME gltf_three_chunked
  COMMAND sh -c "${GLTF_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/three_check.mjs
    ${GLTF_DIR}/chunked/photo128.glb --screenshot ${GLTF_DIR}/chunked/three.png)
set_tests_properties(gltf_three_chunked PROPERTIES FIXTURES_REQUIRED gltf_glb_chunked LABELS "gltf;browser" SKIP_RETURN_CODE 77 TIMEOUT 300)
add_test(NAME gltf_gltftransform_chunked
  COMMAND sh -c "${GLTF_NEED_NODE}; exec node \"$0\" \"$@\"" ${PROJECT_SOURCE_DIR}/tests/js/gltftransform_check.mjs ${GLTF_DIR}/chunked/photo128.glb)
set_tests_properties(gltf_gltftransform_chunked PROPERTIES FIXTURES_REQUIRED gltf_glb_chunked LABELS gltf SKIP_RETURN_CODE 77 TIMEOUT 120)
