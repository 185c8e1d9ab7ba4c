# Blender at real size (label realsize, beside realsize.cmake's clients, whose inputs it shares): a 256x256
# `felt-sample photo` and the textured `felt-sample torus` at felt's default density, written with
# --compress none (Blender 3.4 reads neither Draco nor meshopt), every layer in 6 glTF primitives (felt's
# chunks of ExportSettings::chunkVertices vertices), imported and rendered by scripts/blender_felt.py and
# judged by tests/blender/realsize_check.py: the imported vertices are the report's, a sample of the
# colours the file's COLOR_0 (traced primitive by primitive), and the render from felt's view correlates
# with felt's preview (r >= 0.9 per channel on 64x64 blocks). scripts/realsize-table reads the two tests
# into its Blender column (rows "default": the same strands, written --compress none).
#   ctest --test-dir build-<you> -L realsize        (the default suite: ctest -LE realsize)
# Each Blender run takes 3-4.5 minutes and 4.5 GB here, so the two never run at once (RESOURCE_LOCK).
# Skipped, with the reason, when blender is not on PATH (apt-get install blender python3-numpy).
foreach(run photo torus)
  if(run STREQUAL "photo")
    set(stem photo256)
    set(input ${RS_DIR}/photo256.png)
  else()
    set(stem torus)
    set(input ${RS_DIR}/torus.glb)
  endif()
  set(out ${RS_DIR}/${run}_blender)
  felt_add_run(realsize_felt_${run}_blender ${input} ${out} --compress none --no-vdb --quiet)
  set_tests_properties(realsize_felt_${run}_blender PROPERTIES
    FIXTURES_REQUIRED rs_inputs FIXTURES_SETUP rs_${run}_blender LABELS realsize TIMEOUT 600)
  add_test(NAME realsize_blender_${run}
    COMMAND sh -c "command -v blender >/dev/null || { echo 'SKIP: blender not on PATH (apt-get install blender python3-numpy)'; exit 77; }; exec blender -b --factory-startup --python-exit-code 1 --python \"$0\" -- \"$@\""
      ${PROJECT_SOURCE_DIR}/tests/blender/realsize_check.py ${out}/${stem}.glb ${out}/blender.png --samples 4 --size 384)
  set_tests_properties(realsize_blender_${run} PROPERTIES FIXTURES_REQUIRED rs_${run}_blender
    LABELS realsize SKIP_RETURN_CODE 77 TIMEOUT 1800 RESOURCE_LOCK realsize_blender)
endforeach()
