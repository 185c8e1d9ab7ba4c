# The default .glb leaves out what cannot be seen and simplifies straight strands (src/visibility.cpp), at
# an equal look: on a 96 px `felt-sample photo` (picture style, Draco lines), three.js's front render of
# the default .glb must correlate >= 0.98 per channel, per pixel, with that of the .glb with every strand
# and every vertex (--keep-hidden --simplify 0), and hold fewer segments (tests/js/three_time.mjs;
# docs/clients.md, docs/glb-size.md).
#   ctest --test-dir build -L glb_light
set(GLB_LIGHT_DIR ${CMAKE_CURRENT_BINARY_DIR}/glb_light)
set(GLB_LIGHT_NEED_NODE "command -v node >/dev/null || { echo 'SKIP: node not on PATH (scripts/setup --test)'; exit 77; }")

add_test(NAME glb_light_sample_image
  COMMAND sh -c "mkdir -p '${GLB_LIGHT_DIR}' && exec \"$0\" photo '${GLB_LIGHT_DIR}/photo96.png' 96" $<TARGET_FILE:felt-sample>)
set_tests_properties(glb_light_sample_image PROPERTIES FIXTURES_SETUP glb_light_image LABELS "glb_light;browser")

felt_add_run(glb_light_felt_default ${GLB_LIGHT_DIR}/photo96.png ${GLB_LIGHT_DIR}/light --no-vdb --quiet)
felt_add_run(glb_light_felt_full ${GLB_LIGHT_DIR}/photo96.png ${GLB_LIGHT_DIR}/full --keep-hidden --simplify 0 --no-vdb --quiet)
set_tests_properties(glb_light_felt_default glb_light_felt_full PROPERTIES
  FIXTURES_REQUIRED glb_light_image FIXTURES_SETUP glb_light_glb LABELS "glb_light;browser")

# Both rendered, then compared: fewer segments, the same picture (and the preview, which draws every
# strand, the same bytes).
add_test(NAME glb_light_three_look
  COMMAND sh -c "${GLB_LIGHT_NEED_NODE}; d='${GLB_LIGHT_DIR}'; t='${PROJECT_SOURCE_DIR}/tests/js/three_time.mjs'; \
node \"$t\" \"$d/full/photo96.glb\" --screenshot \"$d/full/three.png\" && \
node \"$t\" \"$d/light/photo96.glb\" --screenshot \"$d/light/three.png\" && \
cmp \"$d/full/photo96.png\" \"$d/light/photo96.png\" && \
node -e 'const f=require(process.argv[1]),l=require(process.argv[2]); console.log(\"glb_light: \"+l.glb.segments+\" of \"+f.glb.segments+\" segments, \"+l.glb.bytes+\" of \"+f.glb.bytes+\" bytes\"); if(!(l.glb.segments<0.75*f.glb.segments)) process.exit(1)' \"$d/full/photo96.json\" \"$d/light/photo96.json\" && \
exec node \"$t\" --compare \"$d/full/three.png\" \"$d/light/three.png\" --min 0.98")
set_tests_properties(glb_light_three_look PROPERTIES FIXTURES_REQUIRED glb_light_glb LABELS "glb_light;browser" SKIP_RETURN_CODE 77 TIMEOUT 600)
