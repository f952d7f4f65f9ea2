cmake_minimum_required(VERSION 3.20)
# C is needed as well as C++: PCL's config pulls in VTK, whose MPI dependency wants MPI::MPI_C.
project(sweepmap VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Fast visual-coverage mission planning for drone teams (Sweep-Your-Map)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SWEEPMAP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SWEEPMAP_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(SWEEPMAP_WERROR "Treat warnings as errors on sweepmap's own targets" OFF)
set(SWEEPMAP_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "The project's shared/ folder (meshes, mTSPLib files); tests that need it skip when absent")

# Development aid while several people work in one tree: leave modules out of this build
# (their src/<m>/, tests/<m>/, apps/sweepmap/cmd_<m>.cpp and benchmarks/<m>_*_bench.cpp).
set(SWEEPMAP_SKIP_MODULES "" CACHE STRING "modules to leave out of this build (development only)")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(SweepmapDependencies)
include(SweepmapWarnings)

# ---------------------------------------------------------------------------------------------
# The library. Heavy third-party headers (PCL, CGAL, Ceres, OpenCV, assimp, Embree) stay inside
# src/: the public headers only need Eigen, so users and our own tests compile quickly.
file(GLOB_RECURSE SWEEPMAP_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
foreach(m IN LISTS SWEEPMAP_SKIP_MODULES)
  list(FILTER SWEEPMAP_SOURCES EXCLUDE REGEX "/src/${m}/")
endforeach()
file(GLOB_RECURSE SWEEPMAP_HEADERS CONFIGURE_DEPENDS
     "${CMAKE_CURRENT_SOURCE_DIR}/include/sweepmap/*.hpp")
add_library(sweepmap SHARED ${SWEEPMAP_SOURCES} ${SWEEPMAP_HEADERS})
add_library(sweepmap::sweepmap ALIAS sweepmap)
set_target_properties(sweepmap PROPERTIES VERSION ${PROJECT_VERSION}
                                          SOVERSION ${PROJECT_VERSION_MAJOR}
                                          CXX_VISIBILITY_PRESET default)
target_include_directories(sweepmap PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(sweepmap PUBLIC cxx_std_20)
target_link_libraries(sweepmap
  PUBLIC Eigen3::Eigen
  PRIVATE ${SWEEPMAP_PRIVATE_DEPS})
sweepmap_warnings(sweepmap)

configure_file(cmake/version.hpp.in "${CMAKE_CURRENT_BINARY_DIR}/include/sweepmap/version.hpp" @ONLY)

# ---------------------------------------------------------------------------------------------
# The command-line tool: one file per subcommand under apps/sweepmap/.
file(GLOB SWEEPMAP_APP_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/apps/sweepmap/*.cpp")
foreach(m IN LISTS SWEEPMAP_SKIP_MODULES)
  list(FILTER SWEEPMAP_APP_SOURCES EXCLUDE REGEX "/cmd_${m}[._]")
endforeach()
add_executable(sweepmap_cli ${SWEEPMAP_APP_SOURCES})
set_target_properties(sweepmap_cli PROPERTIES OUTPUT_NAME sweepmap
                                              RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
target_link_libraries(sweepmap_cli PRIVATE sweepmap CLI11::CLI11 nlohmann_json::nlohmann_json)
sweepmap_warnings(sweepmap_cli)

# ---------------------------------------------------------------------------------------------
include(SweepmapInstall)

if(SWEEPMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SWEEPMAP_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

# Formatting: `cmake --build build --target format` rewrites, `format-check` only checks.
find_program(CLANG_FORMAT_EXE NAMES clang-format clang-format-14)
if(CLANG_FORMAT_EXE)
  file(GLOB_RECURSE SWEEPMAP_FORMAT_FILES CONFIGURE_DEPENDS
       include/*.hpp src/*.cpp src/*.hpp apps/*.cpp apps/*.hpp tests/*.cpp tests/*.hpp
       benchmarks/*.cpp benchmarks/*.hpp)
  add_custom_target(format COMMAND ${CLANG_FORMAT_EXE} -i ${SWEEPMAP_FORMAT_FILES}
                    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} COMMENT "clang-format -i")
  add_custom_target(format-check
                    COMMAND ${CLANG_FORMAT_EXE} --dry-run -Werror ${SWEEPMAP_FORMAT_FILES}
                    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} COMMENT "clang-format check")
endif()
