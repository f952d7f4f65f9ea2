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

# cluster_pcl_bench runs PCL's RegionGrowing beside our DBSCAN: it links PCL's segmentation
# directly (libpcl-dev, already a dependency of the library).
if(TARGET cluster_pcl_bench)
  find_package(PCL 1.13 QUIET COMPONENTS common kdtree search segmentation)
  target_include_directories(cluster_pcl_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(cluster_pcl_bench PRIVATE ${PCL_LIBRARIES} TBB::tbb)
endif()

# eval_coverable_bench and eval_misses_bench run their own TBB loops.
foreach(name eval_coverable_bench eval_misses_bench)
  if(TARGET ${name})
    target_link_libraries(${name} PRIVATE TBB::tbb)
  endif()
endforeach()

# map_open3d_bench compares the TSDF integration with Open3D's ScalableTSDFVolume. Open3D
# (Debian libopen3d-dev) is optional and used by this benchmark only: without it the program is
# a stub that says it was skipped.
if(TARGET map_open3d_bench)
  find_package(Open3D QUIET)
  if(Open3D_FOUND)
    message(STATUS "sweepmap: map_open3d_bench against Open3D ${Open3D_VERSION}")
    target_link_libraries(map_open3d_bench PRIVATE Open3D::Open3D)
    target_compile_definitions(map_open3d_bench PRIVATE SWEEPMAP_HAVE_OPEN3D=1)
    # Open3D parallelises with OpenMP: the benchmark sets its thread count (1 and 2).
    find_package(OpenMP QUIET COMPONENTS CXX)
    if(OpenMP_CXX_FOUND)
      target_link_libraries(map_open3d_bench PRIVATE OpenMP::OpenMP_CXX)
      target_compile_definitions(map_open3d_bench PRIVATE SWEEPMAP_HAVE_OPENMP=1)
    endif()
  else()
    message(STATUS "sweepmap: Open3D not found, map_open3d_bench is a stub (libopen3d-dev)")
  endif()
endif()
