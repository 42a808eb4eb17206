# An outside project that uses an installed sprune (tests/install/run.cmake
# configures it with -DCMAKE_PREFIX_PATH=<the prefix>); the example of docs/api.md.
cmake_minimum_required(VERSION 3.25)
project(sprune_outside LANGUAGES CXX)

find_package(sprune 0.1 CONFIG REQUIRED)
message(STATUS "sprune ${sprune_VERSION} from ${sprune_DIR}")
message(STATUS "sprune program ${SPRUNE_EXECUTABLE}")

add_executable(prune_example main.cpp)
target_link_libraries(prune_example PRIVATE sprune::sprune sprune::render)
foreach(target sprune::sprune sprune::render sprune::lab)
  if(NOT TARGET ${target})
    message(FATAL_ERROR "the package gives no target ${target}")
  endif()
endforeach()
