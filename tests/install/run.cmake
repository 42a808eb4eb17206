# The install test (CTest: install_package). Installs the build into a
# temporary prefix, checks what was installed, builds tests/install/ (an
# outside project) against it with find_package(sprune), and checks that its
# program reads, prunes and renders a file made by the installed `sprune` as
# the installed `sprune` itself does.
#
#   cmake -DBUILD_DIR=... -DSOURCE_DIR=.../tests/install -DWORK_DIR=... -DLIBDIR=lib
#         -DLIBEXECDIR=libexec -DCXX_COMPILER=... -DGENERATOR=... -P run.cmake
cmake_minimum_required(VERSION 3.25)

foreach(var BUILD_DIR SOURCE_DIR WORK_DIR LIBDIR LIBEXECDIR CXX_COMPILER GENERATOR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run.cmake: -D${var}=... is required")
  endif()
endforeach()

set(prefix ${WORK_DIR}/prefix)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})

# Runs a command; stops the test with its output if it fails. The standard
# output goes to the variable named by OUT, if given.
function(run step)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "OUT" "COMMAND")
  execute_process(COMMAND ${arg_COMMAND} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err WORKING_DIRECTORY ${WORK_DIR})
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${step} failed (${rc}):\n${out}\n${err}")
  endif()
  if(arg_OUT)
    set(${arg_OUT} "${out}" PARENT_SCOPE)
  endif()
endfunction()

function(expect what actual expected)
  if(NOT "${actual}" STREQUAL "${expected}")
    message(FATAL_ERROR "${what}: got '${actual}', expected '${expected}'")
  endif()
  message(STATUS "ok: ${what} = ${actual}")
endfunction()

# 1. Install, and check that everything is where the package says.
run("cmake --install" COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
file(REAL_PATH ${SOURCE_DIR}/../../include include_dir)
file(GLOB_RECURSE headers RELATIVE ${include_dir} ${include_dir}/sprune/*.h)
list(LENGTH headers header_count)
if(header_count EQUAL 0)
  message(FATAL_ERROR "no headers found in the source tree")
endif()
foreach(path bin/sprune ${LIBEXECDIR}/sprune/sprune-calibrate ${LIBEXECDIR}/sprune/sprune-full
        ${LIBDIR}/libsprune.a ${LIBDIR}/libsprune_render.a ${LIBDIR}/libsprune_lab.a
        ${LIBDIR}/cmake/sprune/sprune-config.cmake
        ${LIBDIR}/cmake/sprune/sprune-config-version.cmake
        ${LIBDIR}/cmake/sprune/sprune-targets.cmake)
  if(NOT EXISTS ${prefix}/${path})
    message(FATAL_ERROR "not installed: ${prefix}/${path}")
  endif()
endforeach()
foreach(header ${headers})
  if(NOT EXISTS ${prefix}/include/${header})
    message(FATAL_ERROR "header not installed: ${prefix}/include/${header}")
  endif()
endforeach()
message(STATUS "ok: installed bin/sprune, ${LIBEXECDIR}/sprune/sprune-{calibrate,full}, "
               "${LIBDIR}/libsprune{,_render,_lab}.a, "
               "${LIBDIR}/cmake/sprune/, ${header_count} headers")

# The example docs/api.md shows is this main.cpp, as it is.
file(READ ${SOURCE_DIR}/main.cpp example_source)
file(READ ${SOURCE_DIR}/../../docs/api.md api_page)
string(FIND "${api_page}" "```cpp\n${example_source}```" example_at)
if(example_at EQUAL -1)
  message(FATAL_ERROR "docs/api.md does not show tests/install/main.cpp as it is")
endif()
message(STATUS "ok: docs/api.md shows tests/install/main.cpp")

# 2. Configure and build the outside project against the prefix alone.
run("configuring the outside project" OUT configure_log COMMAND ${CMAKE_COMMAND}
    -S ${SOURCE_DIR} -B ${WORK_DIR}/build -G ${GENERATOR} -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_PREFIX_PATH=${prefix})
if(NOT configure_log MATCHES "sprune ([0-9.]+) from ([^\n]*)")
  message(FATAL_ERROR "the outside project did not report the package:\n${configure_log}")
endif()
expect("package directory" "${CMAKE_MATCH_2}" "${prefix}/${LIBDIR}/cmake/sprune")
run("building the outside project" COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR}/build)

# 3. A file from the installed program; the outside program's view of it
#    against the installed program's.
set(sprune ${prefix}/bin/sprune)
set(u 0.5)
run("sprune generate" COMMAND ${sprune} generate plant --leaves 2000 --seed 3 -o plant.ply)
run("sprune prepare" COMMAND ${sprune} prepare plant.ply -o plant.sprune)
run("sprune info" OUT info_json COMMAND ${sprune} info plant.sprune --json)
run("sprune prune" OUT prune_json COMMAND ${sprune} prune plant.sprune --u ${u} -o pruned.ply --json)
string(JSON elements GET "${info_json}" elements)
string(JSON kept GET "${prune_json}" kept)
string(JSON alpha GET "${prune_json}" alpha)
expect("elements (sprune info)" "${elements}" 2000)
if(NOT kept GREATER 0 OR NOT kept LESS elements)
  message(FATAL_ERROR "sprune prune kept ${kept} of ${elements} at u = ${u}")
endif()

# The installed `sprune` hands render and calibrate to the programs in
# libexec/sprune.
run("sprune render" COMMAND ${sprune} render plant.sprune --u ${u} --width 16 --spp 1 --quiet -o render.png)
if(NOT EXISTS ${WORK_DIR}/render.png)
  message(FATAL_ERROR "the installed sprune render wrote no render.png")
endif()
run("sprune calibrate" COMMAND ${sprune} calibrate plant.sprune --directions 4 --resolution 16 -o calibrated.sprune)
run("sprune info of the calibrated file" OUT calibrated_json COMMAND ${sprune} info calibrated.sprune --json)
string(JSON calibrated_version GET "${calibrated_json}" version)
expect("version of the calibrated file" "${calibrated_version}" 2)

run("the outside program" OUT example COMMAND ${WORK_DIR}/build/prune_example plant.sprune ${u})
message(STATUS "prune_example printed:\n${example}")
if(NOT example MATCHES "elements ([0-9]+)\nkept ([0-9]+)\nalpha ([^\n]+)\nrendered ([0-9]+)x([0-9]+): ([0-9]+) elements loaded, ([0-9]+) pixels covered\n")
  message(FATAL_ERROR "unexpected output of prune_example:\n${example}")
endif()
set(example_alpha ${CMAKE_MATCH_3})
expect("elements (the outside program)" "${CMAKE_MATCH_1}" "${elements}")
expect("kept (the outside program)" "${CMAKE_MATCH_2}" "${kept}")
expect("image size" "${CMAKE_MATCH_4}x${CMAKE_MATCH_5}" "64x64")
expect("elements the render loaded" "${CMAKE_MATCH_6}" "${kept}")
if(NOT CMAKE_MATCH_7 GREATER 0 OR NOT CMAKE_MATCH_7 LESS 4096)
  message(FATAL_ERROR "the render covered ${CMAKE_MATCH_7} of 4096 pixels")
endif()
message(STATUS "ok: the render covered ${CMAKE_MATCH_7} of 4096 pixels")
# Both print alpha exactly (%.17g, and JSON's shortest form that reads back
# the same): compared as numbers.
if(NOT example_alpha EQUAL alpha)
  message(FATAL_ERROR "alpha: the outside program ${example_alpha}, sprune prune ${alpha}")
endif()
message(STATUS "ok: alpha = ${alpha}")
