# The default .glb writes the picture style's opaque base layers as one textured quad, and leaves out
# what cannot be seen and simplifies straight strands (src/visibility.cpp, planGlb), at an equal look: on a
# 96 px `felt-sample photo` (picture style, Draco lines), three.js's front render of that .glb must
# correlate >= 0.98 per channel, per pixel, with that of the .glb with every strand and every vertex
# (--keep-hidden --simplify 0), hold under 30% of its segments and 45% of its bytes, and carry the base:
# a 'core' node whose material is the masked, textured base (tests/js/three_time.mjs; docs/glb-size.md).
# The time to the first frame is not asserted (the machine is shared; docs/glb-size.md has it measured).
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
node -e 'const f=require(process.argv[1]),l=require(process.argv[2]); console.log(\"glb_light: \"+l.glb.segments+\" of \"+f.glb.segments+\" segments, \"+l.glb.bytes+\" of \"+f.glb.bytes+\" bytes\"); if(!(l.glb.segments<0.3*f.glb.segments&&l.glb.bytes<0.45*f.glb.bytes)) process.exit(1)' \"$d/full/photo96.json\" \"$d/light/photo96.json\" && \
node -e 'const b=require(\"fs\").readFileSync(process.argv[1]),j=JSON.parse(b.subarray(20,20+b.readUInt32LE(12)));const n=j.nodes.find(x=>x.name===\"core\"),m=n&&j.meshes[n.mesh].primitives[0],mat=m&&j.materials[m.material];console.log(\"glb_light: base \"+JSON.stringify(mat));if(!(mat&&mat.alphaMode===\"MASK\"&&mat.pbrMetallicRoughness.baseColorTexture&&j.images.length===1))process.exit(1)' \"$d/light/photo96.glb\" && \
exec node \"$t\" --compare \"$d/full/three.png\" \"$d/light/three.png\" --min 0.98")
set_tests_properties(glb_light_three_look PROPERTIES FIXTURES_REQUIRED glb_light_glb LABELS "glb_light;browser" SKIP_RETURN_CODE 77 TIMEOUT 600)
