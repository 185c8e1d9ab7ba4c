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
include(GoogleTest)
gtest_discover_tests(felt_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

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

# Fuzzing (tests/fuzz): felt_fuzz, a seeded mutation loop over the image reader and the option parser.
# Under FELT_SANITIZE the label 'fuzz' runs each target for FELT_FUZZ_SECONDS (ASan and UBSan find
# what a plain build would not), in parallel on two cores: about that long in all.
#   cmake -S . -B build-sanitize -DFELT_SANITIZE=ON && cmake --build build-sanitize --target felt_fuzz
#   ctest --test-dir build-sanitize -L fuzz
add_executable(felt_fuzz fuzz/fuzz.cpp fuzz/main.cpp)
target_link_libraries(felt_fuzz PRIVATE felt_core)
set(FELT_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs in the 'fuzz' test label")
if(FELT_SANITIZE)
  foreach(target image options)
    add_test(NAME fuzz_${target} COMMAND felt_fuzz ${target} --seconds ${FELT_FUZZ_SECONDS} --seed 1)
    set_tests_properties(fuzz_${target} PROPERTIES LABELS fuzz TIMEOUT 600)
  endforeach()
endif()
