cmake_minimum_required(VERSION 3.22)
project(felt VERSION 0.1.0 LANGUAGES CXX)

# felt: image -> 3D felt object (O'Donovan and Mould, NPAR 2006). See src/felt.h for the pipeline.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
option(FELT_NATIVE "Tune for this CPU (-march=native)" OFF)
option(FELT_TESTS "Build the tests" ON)
option(FELT_BENCH "Build the benchmark" ON)

# Debian 12 packages. OpenVDB ships its Find module outside CMake's default search path, in the
# architecture's library folder (x86_64-linux-gnu, aarch64-linux-gnu, ...).
find_path(FELT_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB /usr/lib/cmake/OpenVDB
        /usr/local/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB
  DOC "folder holding OpenVDB's FindOpenVDB.cmake")
if(NOT FELT_OPENVDB_MODULE_DIR)
  message(FATAL_ERROR "FindOpenVDB.cmake not found (apt-get install libopenvdb-dev; or set FELT_OPENVDB_MODULE_DIR)")
endif()
list(APPEND CMAKE_MODULE_PATH ${FELT_OPENVDB_MODULE_DIR})
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(glm REQUIRED)
# Debian's OpenImageIO CMake config names /usr/include/opencv4 (absent without OpenCV) in its include
# path, which CMake rejects; pkg-config describes the same library without it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(TinyGLTF CONFIG REQUIRED)     # models are read with it; a shared library on Debian: never define TINYGLTF_IMPLEMENTATION
find_package(draco CONFIG REQUIRED)
find_package(meshoptimizer CONFIG REQUIRED)
find_package(assimp CONFIG REQUIRED)             # OBJ, FBX, Collada, PLY, STL models (libassimp-dev)
find_package(nlohmann_json CONFIG REQUIRED)      # to decode compressed glTF before tinygltf reads it
# NanoVDB (Debian's libnanovdb-dev) is header-only: --nanovdb converts the .vdb with it.
find_path(NANOVDB_INCLUDE_DIR nanovdb/util/OpenToNanoVDB.h)
if(NOT NANOVDB_INCLUDE_DIR)
  message(FATAL_ERROR "NanoVDB headers (nanovdb/util/OpenToNanoVDB.h) not found: apt-get install libnanovdb-dev (scripts/setup)")
endif()

add_compile_options(-Wall -Wextra -Wshadow)
if(FELT_NATIVE)
  add_compile_options(-march=native)
endif()
# AddressSanitizer + UndefinedBehaviorSanitizer (float-to-int overflow included; GCC's "undefined" leaves
# it out), every report fatal: scripts/test --sanitize, and the fuzz label (tests/fuzz).
option(FELT_SANITIZE "Build with ASan and UBSan" OFF)
if(FELT_SANITIZE)
  set(FELT_SANITIZE_FLAGS -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_options(${FELT_SANITIZE_FLAGS})
  add_link_options(${FELT_SANITIZE_FLAGS})
endif()

# The felt model and its stages (src/), the model readers (src/readers/: tinygltf and Assimp, the only
# code that includes their headers, the tests aside), and the exporters, the only code that includes
# Draco, meshoptimizer and OpenVDB headers (exporters/; the GLB is written by hand, and the tests read it
# back with tinygltf).
add_library(felt_core STATIC
  src/felt.cpp src/settings.cpp src/cli.cpp src/util.cpp src/image.cpp src/surface.cpp src/mesh.cpp
  src/fibers.cpp src/shadow.cpp src/lighting.cpp src/visibility.cpp src/preview.cpp src/atlas.cpp src/samples.cpp src/outputs.cpp src/tiles.cpp
  src/readers/model.cpp src/readers/model_assimp.cpp
  exporters/gltf.cpp exporters/shells.cpp exporters/vdb.cpp exporters/nanovdb.cpp exporters/image.cpp exporters/report.cpp exporters/merge.cpp exporters/usd.cpp)
target_include_directories(felt_core PUBLIC src src/readers exporters)
target_link_libraries(felt_core PUBLIC glm::glm TBB::tbb PkgConfig::OIIO
  PRIVATE OpenVDB::openvdb TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer assimp::assimp
  nlohmann_json::nlohmann_json)

add_executable(felt src/main.cpp)
target_link_libraries(felt PRIVATE felt_core)

add_executable(felt-sample src/sample_main.cpp)
target_link_libraries(felt-sample PRIVATE felt_core)

if(FELT_BENCH)
  add_executable(felt_bench bench/bench.cpp)
  target_link_libraries(felt_bench PRIVATE felt_core)
  add_executable(felt_look bench/look.cpp)   # how the felt looks, measured over photos and the samples
  target_link_libraries(felt_look PRIVATE felt_core)
  add_executable(felt_touch bench/touch.cpp) # what first-touching memory costs on this machine, apart from felt
  target_link_libraries(felt_touch PRIVATE felt_core)
endif()

if(FELT_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
