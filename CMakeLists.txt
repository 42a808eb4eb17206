cmake_minimum_required(VERSION 3.25)
project(sprune VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPRUNE_TESTS "Build the tests" ON)
option(SPRUNE_BENCH "Build the benchmarks" ON)
option(SPRUNE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SPRUNE_FUZZ "Build the libFuzzer targets in fuzz/ (clang; implies SPRUNE_SANITIZE)" OFF)

add_compile_options(-Wall -Wextra -Wshadow)
if(SPRUNE_SANITIZE OR SPRUNE_FUZZ)
  # Undefined behaviour is an error, not a warning: the first report aborts
  # (a test or fuzz input that triggers one fails).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SPRUNE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SPRUNE_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  # Coverage instrumentation everywhere, libFuzzer's main only in the fuzz
  # targets: one build gives both the sanitized tests and the fuzzers.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)

# The core library: elements, order, pruning math (src/core), and file I/O
# (src/io). Nothing heavy: no Embree, no image library.
file(GLOB SPRUNE_CORE_SOURCES CONFIGURE_DEPENDS src/core/*.cpp src/io/*.cpp src/scene/*.cpp)
add_library(sprune ${SPRUNE_CORE_SOURCES})
target_include_directories(sprune PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(sprune PRIVATE PkgConfig::XXHASH tinyobjloader::tinyobjloader)

# The renderer and the image metrics: Embree, TBB and OpenImageIO. Depends on
# the core, never the other way round. OpenImageIO is linked through
# pkg-config: its CMake config names /usr/include/opencv4, absent on Debian
# without libopencv-dev.
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
file(GLOB SPRUNE_RENDER_SOURCES CONFIGURE_DEPENDS src/render/*.cpp src/metrics/*.cpp)
if(SPRUNE_RENDER_SOURCES)
  add_library(sprune_render ${SPRUNE_RENDER_SOURCES})
  target_link_libraries(sprune_render PUBLIC sprune PRIVATE embree TBB::tbb PkgConfig::OIIO
    nlohmann_json::nlohmann_json)
else()
  add_library(sprune_render INTERFACE)
  target_link_libraries(sprune_render INTERFACE sprune)
endif()

# The command line: one file per subcommand, thin over the library.
file(GLOB SPRUNE_CLI_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
add_executable(sprune_cli ${SPRUNE_CLI_SOURCES})
set_target_properties(sprune_cli PROPERTIES OUTPUT_NAME sprune)
target_link_libraries(sprune_cli PRIVATE sprune sprune_render CLI11::CLI11 nlohmann_json::nlohmann_json)

if(SPRUNE_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB SPRUNE_TEST_SOURCES CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(sprune_tests ${SPRUNE_TEST_SOURCES})
  target_link_libraries(sprune_tests PRIVATE sprune sprune_render GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(sprune_tests PRIVATE
    SPRUNE_CLI_PATH="$<TARGET_FILE:sprune_cli>"
    SPRUNE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  add_dependencies(sprune_tests sprune_cli)
  include(GoogleTest)
  gtest_discover_tests(sprune_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

if(SPRUNE_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB SPRUNE_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  add_executable(sprune_bench ${SPRUNE_BENCH_SOURCES})
  target_link_libraries(sprune_bench PRIVATE sprune sprune_render benchmark::benchmark)
endif()

if(SPRUNE_FUZZ)
  # One target per reader: fuzz/fuzz_<name>.cpp, seeds in fuzz/corpus/<name>/
  # (scripts/fuzz runs them).
  foreach(name sprune ply obj scene)
    add_executable(fuzz_${name} fuzz/fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE sprune sprune_render PkgConfig::XXHASH)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

install(TARGETS sprune sprune_render sprune_cli)
install(DIRECTORY include/sprune DESTINATION include)
