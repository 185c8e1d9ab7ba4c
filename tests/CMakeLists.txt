find_package(GTest REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)  # gltf_test reads the GLB back; a shared library on Debian: never define TINYGLTF_IMPLEMENTATION

# One test binary: one *_test.cpp per module.
file(GLOB FELT_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(felt_tests ${FELT_UNIT_TESTS} test_util.cpp)
target_link_libraries(felt_tests PRIVATE felt_core GTest::gtest GTest::gtest_main
  OpenVDB::openvdb TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer)
target_compile_definitions(felt_tests PRIVATE FELT_BINARY="$<TARGET_FILE:felt>"
  FELT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(felt_tests felt)
# One CTest entry per test suite (TEST(Suite, ...) in the sources), not one per test: each entry pays the
# binary's start-up (the dynamic loader maps about 260 shared libraries, OpenImageIO's and OpenVDB's, 0.3-1 s
# on this kind of VM) once for the whole suite. Run one test with ctest -R unit_Suite, or the binary itself
# with --gtest_filter. unit_suites_registered fails when the binary has a suite this list lacks.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FELT_UNIT_TESTS})  # a new suite re-runs cmake
set(FELT_UNIT_SUITES "")
foreach(f ${FELT_UNIT_TESTS})
  file(STRINGS ${f} heads REGEX "^(TEST|TEST_F)\\([A-Za-z0-9_]+,")
  foreach(h ${heads})
    string(REGEX REPLACE "^(TEST|TEST_F)\\(([A-Za-z0-9_]+),.*" "\\2" suite "${h}")
    list(APPEND FELT_UNIT_SUITES ${suite})
  endforeach()
endforeach()
list(REMOVE_DUPLICATES FELT_UNIT_SUITES)
list(SORT FELT_UNIT_SUITES)
foreach(suite ${FELT_UNIT_SUITES})
  add_test(NAME unit_${suite} COMMAND felt_tests --gtest_filter=${suite}.* --gtest_brief=1)
  set_tests_properties(unit_${suite} PROPERTIES LABELS unit TIMEOUT 600)
endforeach()
list(JOIN FELT_UNIT_SUITES "\n" suites)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/unit_suites.txt "${suites}\n")
add_test(NAME unit_suites_registered
  COMMAND sh -c "\"$0\" --gtest_list_tests | grep '^[A-Za-z0-9_]*[.]$' | tr -d . | LC_ALL=C sort | diff - \"$1\"" $<TARGET_FILE:felt_tests>
    ${CMAKE_CURRENT_BINARY_DIR}/unit_suites.txt)
set_tests_properties(unit_suites_registered PROPERTIES LABELS unit)

# felt_add_run(NAME INPUT OUT [felt args...]): a test that runs felt on INPUT into a fresh folder OUT
# (emptied first, so a stale output can never satisfy a later check).
function(felt_add_run name input out)
  add_test(NAME ${name}
    COMMAND sh -c "rm -rf '${out}' && mkdir -p '${out}' && exec \"$0\" \"$@\"" $<TARGET_FILE:felt>
      ${input} -o ${out} ${ARGN})
endfunction()

# Whole-tool runs: each area adds its own file here (gltf.cmake, preview.cmake, vdb.cmake, viewer.cmake);
# the command line's own whole-tool runs are in cli_test.cpp, through runTool().
file(GLOB FELT_TOOL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmake/*.cmake)
foreach(f ${FELT_TOOL_TESTS})
  include(${f})
endforeach()

# One headless Chromium for every browser client check of the run (tests/js/lib/browser_server.mjs):
# started by the fixture 'browser_start', ended by 'browser_stop', each check in its own browser
# context. A check run alone (ctest -R) gets the fixture too; without the server, a check launches its own.
set(FELT_BROWSER_WS ${CMAKE_CURRENT_BINARY_DIR}/browser.ws)
add_test(NAME browser_start COMMAND sh -c "command -v node >/dev/null || exit 0; exec node \"$0\" start \"$1\""
  ${CMAKE_CURRENT_SOURCE_DIR}/js/lib/browser_server.mjs ${FELT_BROWSER_WS})
add_test(NAME browser_stop COMMAND sh -c "command -v node >/dev/null || exit 0; exec node \"$0\" stop \"$1\""
  ${CMAKE_CURRENT_SOURCE_DIR}/js/lib/browser_server.mjs ${FELT_BROWSER_WS})
set_tests_properties(browser_start PROPERTIES FIXTURES_SETUP browser TIMEOUT 60)
set_tests_properties(browser_stop PROPERTIES FIXTURES_CLEANUP browser TIMEOUT 60)
get_property(felt_all_tests DIRECTORY PROPERTY TESTS)
foreach(t ${felt_all_tests})
  if(t MATCHES "(^|_)(three|babylon|modelviewer|renderer)(_|$)")  # renderer: tiles_renderer_* (cmake/tiles.cmake)
    set_property(TEST ${t} APPEND PROPERTY FIXTURES_REQUIRED browser)
    set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT FELT_BROWSER_WS_FILE=${FELT_BROWSER_WS})
  endif()
endforeach()

# Fuzzing (tests/fuzz): felt_fuzz, a seeded mutation loop over the image reader, the option parser and
# the model readers. Under FELT_SANITIZE the label 'fuzz' runs each target for its runs (ASan and UBSan
# find what a plain build would not), two at a time on two cores: the model target on one core while
# the image and option targets follow each other on the other, about 45 s in all.
# Each first replays its regression inputs (tests/fuzz/regressions/<target>/*.b64).
#   cmake -S . -B build-sanitize -DFELT_SANITIZE=ON && cmake --build build-sanitize --target felt_fuzz
#   ctest --test-dir build-sanitize -L fuzz -j2
add_executable(felt_fuzz fuzz/fuzz.cpp fuzz/main.cpp fuzz/seeds.cpp)
target_link_libraries(felt_fuzz PRIVATE felt_core draco::draco meshoptimizer::meshoptimizer)
# A fixed number of runs, not seconds: run k's input is a function of (seed, k), so the same runs are
# tried on any machine and what passes here passes in CI (a time budget let a faster CI machine reach
# runs no one here had tried). The counts are about 20 s (image, options) and 45 s (model) here.
set(FELT_FUZZ_IMAGE_RUNS 400 CACHE STRING "Runs of the image fuzz target in the 'fuzz' test label")
set(FELT_FUZZ_OPTIONS_RUNS 5000 CACHE STRING "Runs of the option fuzz target in the 'fuzz' test label")
set(FELT_FUZZ_MODEL_RUNS 2800 CACHE STRING "Runs of the model fuzz target in the 'fuzz' test label")
# The label runs in a sanitized build's own ctest, or, with FELT_FUZZ_EXECUTABLE naming such a build's
# felt_fuzz, in this build's ctest beside every other entry (scripts/test: one ctest run, so the fuzz
# shares its two slots with the rest instead of running after them).
set(FELT_FUZZ_EXECUTABLE "" CACHE FILEPATH "A sanitized build's felt_fuzz, run by this build's 'fuzz' label")
set(fuzz_exe "")
if(FELT_SANITIZE)
  set(fuzz_exe $<TARGET_FILE:felt_fuzz>)
elseif(FELT_FUZZ_EXECUTABLE)
  set(fuzz_exe ${FELT_FUZZ_EXECUTABLE})
endif()
if(fuzz_exe)
  foreach(target image options model)
    string(TOUPPER ${target} upper)
    set(cost 20)
    if(target STREQUAL model)
      set(cost 45)
    endif()
    add_test(NAME fuzz_${target} COMMAND ${fuzz_exe} ${target} --runs ${FELT_FUZZ_${upper}_RUNS} --seed 1
      --regressions ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions)
    # LeakSanitizer: one third-party leak suppressed, with its reason (fuzz/lsan.supp).
    set_tests_properties(fuzz_${target} PROPERTIES LABELS fuzz TIMEOUT 600 COST ${cost}
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/lsan.supp:print_suppressions=0")
  endforeach()
endif()
