# CMakeLists.txt of the pp_output_ism controller library (design "pp_output_ism").
#
#   cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#   cmake -S . -B build-m4f -DCMAKE_TOOLCHAIN_FILE=$PWD/cortex-m4f.cmake    # Cortex-M4F: libpp_output_ism.a only
#
# Targets: pp_output_ism_static (libpp_output_ism.a, alias pp_output_ism::pp_output_ism), pp_output_ism_shared
# (libpp_output_ism.so, alias pp_output_ism::pp_output_ism_shared), pp_output_ism_example.
# Options (default ON when this is the top-level project, OFF under add_subdirectory):
#   PP_OUTPUT_ISM_BUILD_EXAMPLE  the example pp_output_ism_example (also OFF when cross-compiling)
#   PP_OUTPUT_ISM_BUILD_SHARED   the shared library (also OFF where the platform has none)
#   PP_OUTPUT_ISM_INSTALL        the install() rules and the package pp_output_ismConfig.cmake
# The static library is always built.
# Build type: CMAKE_BUILD_TYPE is the caller's; only a top-level single-configuration build
# without one defaults to Release. The library's -O2 -ffp-contract=off are on its own targets
# (-O2 in Release, the rest always), never in the global CMAKE_C_FLAGS_*.
#
# As a subproject:  add_subdirectory(<this dir>)  then  target_link_libraries(app PRIVATE pp_output_ism::pp_output_ism)
# Installed:        find_package(pp_output_ism CONFIG REQUIRED)  then the same target_link_libraries.
cmake_minimum_required(VERSION 3.13)

# the version of the workbench that generated the code (its numeric part)
string(REGEX MATCH "^[0-9]+(\\.[0-9]+)*" _pp_output_ism_version "0.1.0")
if(NOT _pp_output_ism_version)
  set(_pp_output_ism_version 0)
endif()
project(pp_output_ism VERSION ${_pp_output_ism_version} LANGUAGES C)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(_pp_output_ism_top_level ON)
else()
  set(_pp_output_ism_top_level OFF)
endif()
if(_pp_output_ism_top_level AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type (none given: the pp_output_ism default)" FORCE)
endif()

get_property(_pp_output_ism_shared_ok GLOBAL PROPERTY TARGET_SUPPORTS_SHARED_LIBS)
if(_pp_output_ism_top_level AND _pp_output_ism_shared_ok)
  set(_pp_output_ism_shared_default ON)
else()
  set(_pp_output_ism_shared_default OFF)
endif()
if(_pp_output_ism_top_level AND NOT CMAKE_CROSSCOMPILING)
  set(_pp_output_ism_example_default ON)
else()
  set(_pp_output_ism_example_default OFF)
endif()
option(PP_OUTPUT_ISM_BUILD_EXAMPLE "Build the example pp_output_ism_example" ${_pp_output_ism_example_default})
option(PP_OUTPUT_ISM_BUILD_SHARED "Build the shared library libpp_output_ism.so" ${_pp_output_ism_shared_default})
option(PP_OUTPUT_ISM_INSTALL "Generate the install rules of pp_output_ism" ${_pp_output_ism_top_level})
if(MSVC)
  set(_pp_output_ism_libm "")
else()
  set(_pp_output_ism_libm m)
endif()
set(PP_OUTPUT_ISM_MATH_LIBRARY "${_pp_output_ism_libm}" CACHE STRING "The C math library the controller links (empty: none)")

# ISO C99, every warning an error; no FMA contraction, so the C rounds as the CasADi
# Function does (the equality tests compare to 1e-12).
set(_pp_output_ism_gnu_options -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wmissing-prototypes -Wstrict-prototypes -Wshadow -Werror)
list(APPEND _pp_output_ism_gnu_options $<$<CONFIG:Release>:-O2>)
list(APPEND _pp_output_ism_gnu_options -ffp-contract=off)

# The library's two files, compiled once for both libraries.
add_library(pp_output_ism_objects OBJECT pp_output_ism.c pp_output_ism_law.c)
set_target_properties(pp_output_ism_objects PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(PP_OUTPUT_ISM_BUILD_SHARED)
  set_target_properties(pp_output_ism_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)
endif()
target_include_directories(pp_output_ism_objects PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(pp_output_ism_objects PRIVATE ${_pp_output_ism_gnu_options})
endif()

set(_pp_output_ism_libraries pp_output_ism_static)
add_library(pp_output_ism_static STATIC $<TARGET_OBJECTS:pp_output_ism_objects>)
set_target_properties(pp_output_ism_static PROPERTIES EXPORT_NAME pp_output_ism)
add_library(pp_output_ism::pp_output_ism ALIAS pp_output_ism_static)
if(PP_OUTPUT_ISM_BUILD_SHARED)
  add_library(pp_output_ism_shared SHARED $<TARGET_OBJECTS:pp_output_ism_objects>)
  set_target_properties(pp_output_ism_shared PROPERTIES EXPORT_NAME pp_output_ism_shared)
  add_library(pp_output_ism::pp_output_ism_shared ALIAS pp_output_ism_shared)
  list(APPEND _pp_output_ism_libraries pp_output_ism_shared)
endif()
include(GNUInstallDirs)
foreach(lib IN LISTS _pp_output_ism_libraries)
  set_target_properties(${lib} PROPERTIES OUTPUT_NAME pp_output_ism)
  target_include_directories(${lib} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  if(PP_OUTPUT_ISM_MATH_LIBRARY)
    target_link_libraries(${lib} PUBLIC ${PP_OUTPUT_ISM_MATH_LIBRARY})
  endif()
endforeach()

if(PP_OUTPUT_ISM_BUILD_EXAMPLE)
  # the real-time pacing (-r) is POSIX and lives in example_clock.c: the example's, not the library's
  add_executable(pp_output_ism_example main.c example_clock.c)
  set_target_properties(pp_output_ism_example PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_link_libraries(pp_output_ism_example PRIVATE pp_output_ism_static)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(pp_output_ism_example PRIVATE ${_pp_output_ism_gnu_options})
  endif()
endif()

if(PP_OUTPUT_ISM_INSTALL)
  include(CMakePackageConfigHelpers)
  set(_pp_output_ism_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/pp_output_ism)
  install(TARGETS ${_pp_output_ism_libraries} EXPORT pp_output_ismTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES pp_output_ism.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(FILES README.md pp_output_ism.json DESTINATION ${CMAKE_INSTALL_DOCDIR})
  install(EXPORT pp_output_ismTargets NAMESPACE pp_output_ism:: DESTINATION ${_pp_output_ism_cmake_dir})
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfig.cmake.in
    "@PACKAGE_INIT@\n"
    "include(\"\${CMAKE_CURRENT_LIST_DIR}/pp_output_ismTargets.cmake\")\n"
    "check_required_components(pp_output_ism)\n")
  configure_package_config_file(${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfig.cmake
    INSTALL_DESTINATION ${_pp_output_ism_cmake_dir})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/pp_output_ismConfigVersion.cmake
    DESTINATION ${_pp_output_ism_cmake_dir})
endif()
