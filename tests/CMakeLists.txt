# One GoogleTest executable per pipeline stage: every tests/<stage>/*_test.cpp joins
# sweepmap_test_<stage>. Add a test file to a stage folder and it is picked up.
include(GoogleTest)

set(SWEEPMAP_TEST_DATA_DIR "${CMAKE_SOURCE_DIR}/data")
get_filename_component(SWEEPMAP_SHARED_DIR_ABS "${SWEEPMAP_SHARED_DIR}" ABSOLUTE)

add_library(sweepmap_test_support INTERFACE)
target_include_directories(sweepmap_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(sweepmap_test_support INTERFACE
  SWEEPMAP_TEST_DATA_DIR="${SWEEPMAP_TEST_DATA_DIR}"
  SWEEPMAP_SHARED_DIR="${SWEEPMAP_SHARED_DIR_ABS}"
  SWEEPMAP_CLI_PATH="$<TARGET_FILE:sweepmap_cli>")
target_link_libraries(sweepmap_test_support INTERFACE sweepmap GTest::gtest GTest::gtest_main)

file(GLOB SWEEPMAP_TEST_STAGES LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
     ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(stage IN LISTS SWEEPMAP_TEST_STAGES)
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${stage} OR stage STREQUAL "install"
     OR stage IN_LIST SWEEPMAP_SKIP_MODULES)
    continue()
  endif()
  file(GLOB stage_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cpp)
  if(NOT stage_sources)
    continue()
  endif()
  set(target sweepmap_test_${stage})
  add_executable(${target} ${stage_sources})
  target_link_libraries(${target} PRIVATE sweepmap_test_support)
  add_dependencies(${target} sweepmap_cli)
  sweepmap_warnings(${target})
  # Tests that need extra private libraries (e.g. assimp to write fixture files) list them in
  # tests/<stage>/deps.cmake as SWEEPMAP_STAGE_TEST_DEPS.
  set(SWEEPMAP_STAGE_TEST_DEPS "")
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/deps.cmake)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${stage}/deps.cmake)
  endif()
  if(SWEEPMAP_STAGE_TEST_DEPS)
    target_link_libraries(${target} PRIVATE ${SWEEPMAP_STAGE_TEST_DEPS})
  endif()
  gtest_discover_tests(${target} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
                       DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${stage})
endforeach()

# The package config works for an outside project: install into a scratch prefix, then
# configure and build tests/install/consumer against it.
add_test(NAME install.find_package_consumer
         COMMAND ${CMAKE_COMMAND}
                 -DSWEEPMAP_BUILD_DIR=${CMAKE_BINARY_DIR}
                 -DSWEEPMAP_CONSUMER_SRC=${CMAKE_CURRENT_SOURCE_DIR}/install/consumer
                 -DSWEEPMAP_SCRATCH=${CMAKE_CURRENT_BINARY_DIR}/install_scratch
                 -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.cmake)
set_tests_properties(install.find_package_consumer PROPERTIES LABELS install TIMEOUT 300)
