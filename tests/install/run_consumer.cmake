# Installs the sweepmap build tree into a scratch prefix, then configures, builds and runs a tiny
# project that uses it through find_package(sweepmap). Fails on the first step that fails.
file(REMOVE_RECURSE "${SWEEPMAP_SCRATCH}")
set(prefix "${SWEEPMAP_SCRATCH}/prefix")
set(build "${SWEEPMAP_SCRATCH}/consumer-build")

function(run_step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
endfunction()

run_step(${CMAKE_COMMAND} --install "${SWEEPMAP_BUILD_DIR}" --prefix "${prefix}")
run_step(${CMAKE_COMMAND} -S "${SWEEPMAP_CONSUMER_SRC}" -B "${build}" -G "${CMAKE_GENERATOR}"
         -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release)
run_step(${CMAKE_COMMAND} --build "${build}")
run_step("${build}/consumer")
message(STATUS "consumer built and ran against ${prefix}")
