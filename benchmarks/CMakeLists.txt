# Google Benchmark programs: one executable per benchmarks/*_bench.cpp.
file(GLOB SWEEPMAP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(m IN LISTS SWEEPMAP_SKIP_MODULES)
  list(FILTER SWEEPMAP_BENCH_SOURCES EXCLUDE REGEX "/${m}_[^/]*_bench.cpp$")
endforeach()
foreach(src IN LISTS SWEEPMAP_BENCH_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE sweepmap benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE
    SWEEPMAP_DATA_DIR="${CMAKE_SOURCE_DIR}/data"
    SWEEPMAP_SHARED_DIR="${SWEEPMAP_SHARED_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
  sweepmap_warnings(${name})
endforeach()
