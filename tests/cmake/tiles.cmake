# Tiles (issue 27, docs/tiles.md): a 128x128 photo in 2x2 tiles, merged (felt --merge), and the tileset
# streamed in NASA-AMMOS 3d-tiles-renderer (npm, three.js; tests/js/tiles-renderer/, its own folder and
# lock file) in headless Chromium: the front view correlates >= 0.95 per channel with the merged preview,
# a far view requests no leaf, a near view loads the leaves (tests/js/tiles_check.mjs).
#   ctest --test-dir build-<you> -L tiles
# The tiles' bit-for-bit agreement with the one-piece run is the unit tests' (tests/tiles_test.cpp).
set(TILES_DIR ${CMAKE_CURRENT_BINARY_DIR}/tiles)
add_test(NAME tiles_sample_image
  COMMAND sh -c "rm -rf '${TILES_DIR}' && mkdir -p '${TILES_DIR}' && exec \"$0\" photo '${TILES_DIR}/photo128.png' 128" $<TARGET_FILE:felt-sample>)
set_tests_properties(tiles_sample_image PROPERTIES FIXTURES_SETUP tiles_image LABELS "tiles;clients")
add_test(NAME tiles_felt_2x2
  COMMAND $<TARGET_FILE:felt> ${TILES_DIR}/photo128.png -o ${TILES_DIR}/t2x2 --tiles 2x2 --no-vdb --quiet)
set_tests_properties(tiles_felt_2x2 PROPERTIES FIXTURES_REQUIRED tiles_image FIXTURES_SETUP tiles_2x2 LABELS "tiles;clients")
add_test(NAME tiles_merge_2x2 COMMAND $<TARGET_FILE:felt> --merge ${TILES_DIR}/t2x2 --quiet)
set_tests_properties(tiles_merge_2x2 PROPERTIES FIXTURES_REQUIRED tiles_2x2 FIXTURES_SETUP tiles_merged LABELS "tiles;clients")
add_test(NAME tiles_renderer_2x2
  COMMAND sh -c "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }; exec node \"$0\" \"$@\""
    ${PROJECT_SOURCE_DIR}/tests/js/tiles_check.mjs ${TILES_DIR}/t2x2 --screenshot ${TILES_DIR}/t2x2/renderer-)
set_tests_properties(tiles_renderer_2x2 PROPERTIES FIXTURES_REQUIRED tiles_merged LABELS "tiles;clients"
  SKIP_RETURN_CODE 77 TIMEOUT 300)
