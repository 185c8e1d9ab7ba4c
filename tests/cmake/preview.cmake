# Preview image, whole tool: felt writes <stem>.png (sRGB 8-bit RGBA) or <stem>.exr (linear half RGBA) at
# the output size (input x --scale), for the front view and for --view; the same seed gives byte-identical
# PNGs at --threads 1 and 2; --no-preview writes none.
#   ctest --test-dir build-<you> -L preview
# The header checks read the file with oiiotool (Debian openimageio-tools); they exit 77 (skipped, reason
# printed) when it is missing. felt runs with --no-glb --no-vdb: those files are not under test here.

set(PREVIEW_DIR ${CMAKE_CURRENT_BINARY_DIR}/preview)
set(PREVIEW_NEED_OIIOTOOL "command -v oiiotool >/dev/null || { echo 'SKIP: oiiotool not on PATH (apt-get install openimageio-tools)'; exit 77; }")

add_test(NAME preview_sample_image
  COMMAND sh -c "mkdir -p '${PREVIEW_DIR}' && exec \"$0\" checker '${PREVIEW_DIR}/checker32.png' 32" $<TARGET_FILE:felt-sample>)
set_tests_properties(preview_sample_image PROPERTIES FIXTURES_SETUP preview_image LABELS preview)

# name | felt flags | what oiiotool --info must print for the written file
set(PREVIEW_CASES
  "front|--quiet|png|128 x +128, 4 channel, uint8 png"
  "exr|--quiet --preview-format exr|exr|128 x +128, 4 channel, half openexr"
  "view|--quiet --view 35,25 --background 1,1,1,0|png|128 x +128, 4 channel, uint8 png"
  "behind|--quiet --view 180,-30 --no-shadow|png|128 x +128, 4 channel, uint8 png")
foreach(c ${PREVIEW_CASES})
  string(REPLACE "|" ";" f "${c}")
  list(GET f 0 name)
  list(GET f 1 flags)
  list(GET f 2 ext)
  list(GET f 3 expect)
  separate_arguments(flags)
  set(out ${PREVIEW_DIR}/${name})
  add_test(NAME preview_${name}
    COMMAND sh -c "${PREVIEW_NEED_OIIOTOOL}; rm -rf '${out}' && mkdir -p '${out}' && \"$0\" \"$@\" && oiiotool --info '${out}/checker32.${ext}'"
      $<TARGET_FILE:felt> ${PREVIEW_DIR}/checker32.png -o ${out} --no-glb --no-vdb ${flags})
  set_tests_properties(preview_${name} PROPERTIES FIXTURES_REQUIRED preview_image LABELS preview
    SKIP_RETURN_CODE 77 PASS_REGULAR_EXPRESSION "${expect}")
endforeach()

add_test(NAME preview_threads_identical
  COMMAND sh -c "rm -rf '${PREVIEW_DIR}/t1' '${PREVIEW_DIR}/t2' && mkdir -p '${PREVIEW_DIR}/t1' '${PREVIEW_DIR}/t2' && \"$0\" '${PREVIEW_DIR}/checker32.png' -o '${PREVIEW_DIR}/t1' --threads 1 --no-glb --no-vdb --quiet && \"$0\" '${PREVIEW_DIR}/checker32.png' -o '${PREVIEW_DIR}/t2' --threads 2 --no-glb --no-vdb --quiet && cmp '${PREVIEW_DIR}/t1/checker32.png' '${PREVIEW_DIR}/t2/checker32.png'" $<TARGET_FILE:felt>)
set_tests_properties(preview_threads_identical PROPERTIES FIXTURES_REQUIRED preview_image LABELS preview)

add_test(NAME preview_disabled
  COMMAND sh -c "rm -rf '${PREVIEW_DIR}/none' && mkdir -p '${PREVIEW_DIR}/none' && \"$0\" '${PREVIEW_DIR}/checker32.png' -o '${PREVIEW_DIR}/none' --no-preview --no-glb --no-vdb --quiet && test -s '${PREVIEW_DIR}/none/checker32.json' && test ! -e '${PREVIEW_DIR}/none/checker32.png'" $<TARGET_FILE:felt>)
set_tests_properties(preview_disabled PROPERTIES FIXTURES_REQUIRED preview_image LABELS preview)
