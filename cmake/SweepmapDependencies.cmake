# Finds every third-party library sweepmap uses. A missing one stops the configure step with the
# name of the Debian package that provides it (scripts/setup.sh installs them all).
include(GNUInstallDirs)

macro(sweepmap_require pkg debian)
  find_package(${pkg} ${ARGN} QUIET)
  if(NOT ${pkg}_FOUND)
    message(FATAL_ERROR "sweepmap needs ${pkg}: install the Debian package '${debian}' "
                        "(or run scripts/setup.sh, which installs every dependency)")
  endif()
  message(STATUS "sweepmap: found ${pkg} ${${pkg}_VERSION}")
endmacro()

sweepmap_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
sweepmap_require(TBB libtbb-dev)
sweepmap_require(nlohmann_json nlohmann-json3-dev)
sweepmap_require(CLI11 libcli11-dev)
sweepmap_require(assimp libassimp-dev)
sweepmap_require(embree libembree-dev 3)
sweepmap_require(OpenCV libopencv-dev COMPONENTS core imgproc imgcodecs)
sweepmap_require(Ceres libceres-dev)
# CGAL 5 is header-only; silence its build-type warning, we set our own flags.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
sweepmap_require(CGAL libcgal-dev)
sweepmap_require(PCL libpcl-dev 1.13 COMPONENTS common kdtree search octree)
if(SWEEPMAP_BUILD_TESTS)
  sweepmap_require(GTest libgtest-dev)
endif()
if(SWEEPMAP_BUILD_BENCHMARKS)
  sweepmap_require(benchmark libbenchmark-dev)
endif()

# Linked privately: none of these headers reach sweepmap's public headers.
set(SWEEPMAP_PRIVATE_DEPS
  TBB::tbb nlohmann_json::nlohmann_json assimp::assimp embree
  opencv_core opencv_imgproc opencv_imgcodecs
  Ceres::ceres CGAL::CGAL ${PCL_LIBRARIES})
