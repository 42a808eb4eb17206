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
option(SPRUNE_PYTHON "Build the Python module and, with SPRUNE_TESTS, its pytest tests (an error if pybind11, pytest or numpy is missing; OFF builds without them)" ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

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
# Debian ships tinygltf compiled, as libtinygltf.so (README.Debian): link it,
# rather than compiling its implementation (and stb's) into the core again.
find_package(TinyGLTF CONFIG REQUIRED)

# The core library: elements, order, pruning math (src/core), and file I/O
# (src/io). Nothing heavy: no Embree, no image library.
file(GLOB SPRUNE_CORE_SOURCES CONFIGURE_DEPENDS src/core/*.cpp src/io/*.cpp src/scene/*.cpp)
add_library(sprune ${SPRUNE_CORE_SOURCES})
target_include_directories(sprune PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(sprune PRIVATE PkgConfig::XXHASH tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF
  nlohmann_json::nlohmann_json)
target_compile_features(sprune PUBLIC cxx_std_20)  # the headers use <span>: so must their users
add_library(sprune::sprune ALIAS sprune)
if(SPRUNE_SANITIZE OR SPRUNE_FUZZ)
  # A sanitized static library needs a sanitized link wherever it is used
  # (SPRUNE_FUZZ: the fuzz branch's option, which implies the sanitizers; its
  # coverage hooks are resolved by the AddressSanitizer runtime).
  target_link_options(sprune INTERFACE $<INSTALL_INTERFACE:-fsanitize=address,undefined>)
endif()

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
    nlohmann_json::nlohmann_json PkgConfig::XXHASH)
else()
  add_library(sprune_render INTERFACE)
  target_link_libraries(sprune_render INTERFACE sprune)
endif()
set_target_properties(sprune_render PROPERTIES EXPORT_NAME render)
add_library(sprune::render ALIAS sprune_render)

# The lab: the paper's experiments and studies (figures, baseline, movie,
# plots) and the tools they drive (ffmpeg, gnuplot, forked children, report
# tables), over the renderer. The renderer never links the lab, and no file
# of the core or the renderer includes a lab header (tests/test_layout.cpp).
file(GLOB SPRUNE_LAB_SOURCES CONFIGURE_DEPENDS src/lab/*.cpp)
add_library(sprune_lab ${SPRUNE_LAB_SOURCES})
target_link_libraries(sprune_lab PUBLIC sprune_render PRIVATE PkgConfig::OIIO nlohmann_json::nlohmann_json)
set_target_properties(sprune_lab PROPERTIES EXPORT_NAME lab)
add_library(sprune::lab ALIAS sprune_lab)

# The command line: one file per subcommand, thin over the library, built
# into three programs so that a command loads only the libraries it uses
# (src/cli/programs.h): `sprune`, the core's commands alone (no Embree, no
# OpenImageIO: it starts in milliseconds); sprune-calibrate, with Embree and
# TBB for calibrate and prepare (unless --no-calibrate); sprune-full, every
# command. A program hands a command it lacks to the one that has it (exec). The helpers
# sit beside `sprune` in the build folder and are installed in
# libexec/sprune; main.cpp is built into each with SPRUNE_CLI_PROGRAM.
set(SPRUNE_CLI_CORE_SOURCES src/cli/demo.cpp src/cli/flags.cpp src/cli/generate.cpp
  src/cli/generate_field.cpp src/cli/generate_fur.cpp src/cli/info.cpp src/cli/prepare.cpp src/cli/programs.cpp src/cli/prune.cpp)
set(SPRUNE_CLI_CALIBRATE_SOURCES src/cli/calibrate.cpp)
file(GLOB SPRUNE_CLI_FULL_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
list(REMOVE_ITEM SPRUNE_CLI_FULL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/main.cpp)
foreach(source ${SPRUNE_CLI_CORE_SOURCES} ${SPRUNE_CLI_CALIBRATE_SOURCES})
  list(REMOVE_ITEM SPRUNE_CLI_FULL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${source})
endforeach()
set(SPRUNE_LIBEXEC_DIR ${CMAKE_INSTALL_LIBEXECDIR}/sprune)
file(RELATIVE_PATH SPRUNE_LIBEXEC_FROM_BIN ${CMAKE_INSTALL_FULL_BINDIR}
  ${CMAKE_INSTALL_FULL_LIBEXECDIR}/sprune)
add_library(sprune_cli_core OBJECT ${SPRUNE_CLI_CORE_SOURCES})
target_link_libraries(sprune_cli_core PUBLIC sprune CLI11::CLI11 nlohmann_json::nlohmann_json)
set_source_files_properties(src/cli/programs.cpp PROPERTIES
  COMPILE_DEFINITIONS SPRUNE_LIBEXEC_FROM_BIN="${SPRUNE_LIBEXEC_FROM_BIN}")
add_library(sprune_cli_calibrate_objects OBJECT ${SPRUNE_CLI_CALIBRATE_SOURCES})
target_link_libraries(sprune_cli_calibrate_objects PUBLIC sprune_cli_core sprune_render)
add_library(sprune_cli_full_objects OBJECT ${SPRUNE_CLI_FULL_SOURCES})
target_link_libraries(sprune_cli_full_objects PUBLIC sprune_cli_core sprune_render sprune_lab)

add_executable(sprune_cli src/cli/main.cpp)
set_target_properties(sprune_cli PROPERTIES OUTPUT_NAME sprune)
target_compile_definitions(sprune_cli PRIVATE SPRUNE_CLI_PROGRAM=0)
target_link_libraries(sprune_cli PRIVATE sprune_cli_core)
add_executable(sprune_cli_calibrate src/cli/main.cpp)
set_target_properties(sprune_cli_calibrate PROPERTIES OUTPUT_NAME sprune-calibrate)
target_compile_definitions(sprune_cli_calibrate PRIVATE SPRUNE_CLI_PROGRAM=1)
target_link_libraries(sprune_cli_calibrate PRIVATE sprune_cli_core sprune_cli_calibrate_objects)
# sprune_render's link line names OpenImageIO, which calibrate's objects never
# use: --as-needed leaves it out of this program.
target_link_options(sprune_cli_calibrate PRIVATE LINKER:--as-needed)
add_executable(sprune_cli_full src/cli/main.cpp)
set_target_properties(sprune_cli_full PROPERTIES OUTPUT_NAME sprune-full)
target_compile_definitions(sprune_cli_full PRIVATE SPRUNE_CLI_PROGRAM=2)
target_link_libraries(sprune_cli_full PRIVATE sprune_cli_core sprune_cli_calibrate_objects sprune_cli_full_objects)
# Building `sprune` builds the programs it hands commands to.
add_dependencies(sprune_cli sprune_cli_calibrate sprune_cli_full)

# The Python module `sprune` (src/python), over the core library only.
# pybind11 would take the first python3 on PATH (a pyenv one, say); the module
# is for Debian's own interpreter unless -DPYTHON_EXECUTABLE says otherwise.
if(SPRUNE_PYTHON AND (SPRUNE_SANITIZE OR SPRUNE_FUZZ))
  # An ASan-instrumented module loads only into a python with the runtime preloaded.
  message(STATUS "SPRUNE_SANITIZE or SPRUNE_FUZZ: the Python module is not built")
  set(SPRUNE_PYTHON OFF)
endif()
if(SPRUNE_PYTHON)
  if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the sprune module")
  endif()
  find_package(pybind11 CONFIG QUIET)
  if(pybind11_FOUND)
    file(GLOB SPRUNE_PYTHON_SOURCES CONFIGURE_DEPENDS src/python/*.cpp)
    # NO_EXTRAS: no link-time optimisation (minutes on two cores, for glue code).
    pybind11_add_module(sprune_python NO_EXTRAS ${SPRUNE_PYTHON_SOURCES})
    set_target_properties(sprune_python PROPERTIES OUTPUT_NAME sprune
      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
    target_compile_definitions(sprune_python PRIVATE SPRUNE_VERSION="${PROJECT_VERSION}")
    target_link_libraries(sprune_python PRIVATE sprune)
  else()
    # Not silently skipped: a build without the module would also run
    # without its tests, and pass.
    message(FATAL_ERROR "pybind11 not found (for ${PYTHON_EXECUTABLE}): install it with scripts/install-deps "
      "(pybind11-dev), or configure with -DSPRUNE_PYTHON=OFF to build without the Python module and its tests")
  endif()
endif()

if(SPRUNE_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB SPRUNE_TEST_SOURCES CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(sprune_tests ${SPRUNE_TEST_SOURCES})
  target_link_libraries(sprune_tests PRIVATE sprune sprune_render sprune_lab GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(sprune_tests PRIVATE
    SPRUNE_CLI_PATH="$<TARGET_FILE:sprune_cli>"
    SPRUNE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  add_dependencies(sprune_tests sprune_cli)
  # The renderer without the lab: every object of sprune_render linked, and
  # not sprune_lab, so that a use of the lab in the renderer fails the build.
  add_executable(sprune_render_alone tests/layout/render_alone.cpp)
  target_link_libraries(sprune_render_alone PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,sprune_render>")
  add_dependencies(sprune_tests sprune_render_alone)
  # LD_PRELOAD fault injector for the output tests (tests/test_full_disk.cpp).
  add_library(sprune_fail_rename MODULE tests/shim/fail_rename.cpp)
  add_dependencies(sprune_tests sprune_fail_rename)
  target_compile_definitions(sprune_tests PRIVATE SPRUNE_FAIL_RENAME_LIB="$<TARGET_FILE:sprune_fail_rename>")
  include(GoogleTest)
  gtest_discover_tests(sprune_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  # The Python module's tests (tests/python), with pytest from Debian.
  if(SPRUNE_PYTHON)
    execute_process(COMMAND ${PYTHON_EXECUTABLE} -c "import pytest, numpy"
      RESULT_VARIABLE SPRUNE_PYTEST_MISSING OUTPUT_QUIET ERROR_QUIET)
    if(SPRUNE_PYTEST_MISSING)
      message(FATAL_ERROR "pytest or numpy missing for ${PYTHON_EXECUTABLE}: the Python tests cannot run. Install "
        "them with scripts/install-deps (python3-pytest, python3-numpy), or configure with -DSPRUNE_PYTHON=OFF "
        "to build without the Python module and its tests")
    endif()
    add_test(NAME python COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
      ${CMAKE_CURRENT_SOURCE_DIR}/tests/python)
    set_tests_properties(python PROPERTIES TIMEOUT 600 ENVIRONMENT
      "PYTHONPATH=$<TARGET_FILE_DIR:sprune_python>;SPRUNE_CLI=$<TARGET_FILE:sprune_cli>;PYTHONDONTWRITEBYTECODE=1")
    add_dependencies(sprune_tests sprune_python)
  endif()
  # sprune farm against a real single-node Slurm (munged, slurmctld and
  # slurmd from Debian, started and stopped by the script): 2 frames in 4
  # tiles against the one-process render, a task failing once resubmitted,
  # one failing twice reported (about 20 s). Skipped where Slurm cannot run
  # (not root, not installed); Release only: the sanitized build's programs
  # run several times slower, and the suite's time is spent elsewhere.
  if(NOT SPRUNE_SANITIZE)
    add_test(NAME slurm_farm COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/slurm/run_farm_test.sh $<TARGET_FILE:sprune_cli>)
    set_tests_properties(slurm_farm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 RUN_SERIAL TRUE)
  endif()
  # sprune's PLY, OBJ and glTF through Blender's importers, and a Blender
  # tree through sprune (tests/blender): skipped where blender is absent.
  add_test(NAME blender_roundtrip
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_roundtrip.py $<TARGET_FILE:sprune_cli>)
  set_tests_properties(blender_roundtrip PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  # A Sapling tree's export pruned to u = 0.1, rendered in Cycles beside the
  # unpruned one (tests/blender/check_cycles.py): the setup (u, the tree's
  # size, the unpruned export, Cycles' noise) and the goal (mean error <=
  # 0.03, detail contrast in [0.8, 1.25]) on the test's view, a view chosen
  # before the export's shading bake existed, where the baked export measured
  # mean error 0.0043 and detail contrast 0.971 (0.386 and 1.352 without the
  # bake). Four other views miss the mean error goal (0.04-0.21):
  # docs/results.md, "A pruned export in Cycles".
  add_test(NAME blender_cycles_export
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_cycles.py $<TARGET_FILE:sprune_cli> --goal)
  set_tests_properties(blender_cycles_export PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400)
  # A fur ball of 20,000 strands pruned to u = 0.1, written as strands
  # (PLY), made curves in Blender and rendered in Cycles beside the
  # unpruned ball (tests/blender/check_strands.py, about 10 s): the setup
  # (u, the curves' radii the files' widths / 2, the ball's size, Cycles'
  # noise). Not the goal (mean error <= 0.03, detail contrast in [0.8,
  # 1.25]), which the export misses: 0.28-0.30 and 1.8-2.1 uncalibrated,
  # 0.033-0.041 and 1.46-1.63 from a calibrated file (--fur, --goal):
  # docs/meshes.md, "Strands in Cycles".
  add_test(NAME blender_strands_export
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_strands.py $<TARGET_FILE:sprune_cli>)
  set_tests_properties(blender_strands_export PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 200)
  if(SPRUNE_PYTHON)
    # The Blender add-on (src/blender; tests/blender/check_addon.py): the
    # Sapling tree pruned by it at render time to u = 0.1 in Cycles against
    # the unpruned (the goal above, and Cycles' peak memory and time
    # reported); its behaviour on a small plant: saves during and after a
    # render keep the original, bad input, 3 animated frames, 200 instances;
    # and the installed add-on enabled in Blender.
    add_test(NAME blender_addon_cycles
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_addon.py $<TARGET_FILE:sprune_cli>
        $<TARGET_FILE_DIR:sprune_python> --cycles)
    set_tests_properties(blender_addon_cycles PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400)
    add_test(NAME blender_addon
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_addon.py $<TARGET_FILE:sprune_cli>
        $<TARGET_FILE_DIR:sprune_python> --behaviour)
    set_tests_properties(blender_addon PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
    add_test(NAME blender_addon_install
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/blender/run.sh check_addon.py $<TARGET_FILE:sprune_cli>
        $<TARGET_FILE_DIR:sprune_python> --install ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(blender_addon_install PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
  endif()
endif()

if(SPRUNE_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB SPRUNE_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  add_executable(sprune_bench ${SPRUNE_BENCH_SOURCES})
  target_link_libraries(sprune_bench PRIVATE sprune sprune_render benchmark::benchmark)
endif()

# Installing: the headers, the three libraries, the `sprune` program and a
# CMake package, so that an outside project's find_package(sprune) gives the
# targets sprune::sprune (the core), sprune::render (the renderer) and
# sprune::lab (the experiments) (docs/api.md).
set(SPRUNE_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/sprune)
install(TARGETS sprune sprune_render sprune_lab EXPORT sprune-targets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS sprune_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS sprune_cli_calibrate sprune_cli_full RUNTIME DESTINATION ${SPRUNE_LIBEXEC_DIR})
install(DIRECTORY include/sprune DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT sprune-targets NAMESPACE sprune:: DESTINATION ${SPRUNE_PACKAGE_DIR})
configure_package_config_file(cmake/sprune-config.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sprune-config.cmake INSTALL_DESTINATION ${SPRUNE_PACKAGE_DIR}
  PATH_VARS CMAKE_INSTALL_BINDIR)
# 0.x: a new minor version may change the API, so only the same minor matches.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sprune-config-version.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sprune-config.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/sprune-config-version.cmake DESTINATION ${SPRUNE_PACKAGE_DIR})

# The Python module, where Debian's python3 and Blender's Python look under
# the prefix (/usr/local/lib/python3.11/dist-packages, or /usr/lib/...), and
# the Blender add-on, where Debian's Blender loads its add-ons from under the
# prefix /usr (share/blender/scripts/addons; under another prefix, Blender's
# Preferences > File Paths > Scripts names PREFIX/share/blender/scripts:
# docs/blender.md). install_paths.py tells the add-on, at install time, where
# the module and the program went under the prefix given then.
set(SPRUNE_BLENDER_ADDON_DIR ${CMAKE_INSTALL_DATADIR}/blender/scripts/addons CACHE STRING
  "Where the Blender add-on is installed, under the prefix")
install(DIRECTORY src/blender/sprune_blender DESTINATION ${SPRUNE_BLENDER_ADDON_DIR}
  PATTERN __pycache__ EXCLUDE)
if(SPRUNE_PYTHON)
  set(SPRUNE_PYTHON_INSTALL_DIR lib/python${PYTHON_VERSION_MAJOR}.${PYTHON_VERSION_MINOR}/dist-packages CACHE STRING
    "Where the Python module is installed, under the prefix")
  install(TARGETS sprune_python LIBRARY DESTINATION ${SPRUNE_PYTHON_INSTALL_DIR})
  install(CODE "file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${SPRUNE_BLENDER_ADDON_DIR}/sprune_blender/install_paths.py\"
    \"# Written by cmake --install: where the sprune module and program went.\\n\"
    \"PYTHONDIR = '\${CMAKE_INSTALL_PREFIX}/${SPRUNE_PYTHON_INSTALL_DIR}'\\n\"
    \"BINDIR = '\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}'\\n\")")
endif()

if(SPRUNE_TESTS)
  # Installs into a temporary prefix, then builds and runs tests/install/ (an
  # outside project) against it with find_package(sprune).
  add_test(NAME install_package COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}
    -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/tests/install
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-test
    -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
    -DLIBEXECDIR=${CMAKE_INSTALL_LIBEXECDIR}
    -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
    -DGENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/install/run.cmake)
  set_tests_properties(install_package PROPERTIES TIMEOUT 600)
endif()

if(SPRUNE_FUZZ)
  # One target per reader: fuzz/fuzz_<name>.cpp, seeds in fuzz/corpus/<name>/
  # (scripts/fuzz runs them).
  foreach(name sprune ply obj gltf scene)
    add_executable(fuzz_${name} fuzz/fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE sprune sprune_render PkgConfig::XXHASH)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
