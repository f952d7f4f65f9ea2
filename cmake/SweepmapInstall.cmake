# Installs the library, headers, CLI and a CMake package config, so an outside project can do
#   find_package(sweepmap REQUIRED)
#   target_link_libraries(app PRIVATE sweepmap::sweepmap)
include(CMakePackageConfigHelpers)

set(SWEEPMAP_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/sweepmap")
set_target_properties(sweepmap PROPERTIES INSTALL_RPATH "$ORIGIN")
set_target_properties(sweepmap_cli PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

install(TARGETS sweepmap EXPORT sweepmapTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS sweepmap_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/sweepmap DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/include/sweepmap/version.hpp"
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sweepmap)
install(EXPORT sweepmapTargets NAMESPACE sweepmap:: DESTINATION ${SWEEPMAP_INSTALL_CMAKEDIR})

configure_package_config_file(cmake/sweepmapConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/sweepmapConfig.cmake"
  INSTALL_DESTINATION ${SWEEPMAP_INSTALL_CMAKEDIR})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/sweepmapConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/sweepmapConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/sweepmapConfigVersion.cmake"
        DESTINATION ${SWEEPMAP_INSTALL_CMAKEDIR})
