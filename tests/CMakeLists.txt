find_package(GTest REQUIRED)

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

# Whole-tool runs: each area adds its own file here (cli.cmake, vdb.cmake, gltf.cmake, viewer.cmake, ...).
file(GLOB FELT_TOOL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmake/*.cmake)
foreach(f ${FELT_TOOL_TESTS})
  include(${f})
endforeach()
