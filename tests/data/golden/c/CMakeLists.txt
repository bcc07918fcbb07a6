# CMakeLists.txt of the pp_output_ism controller library (design "pp_output_ism").
#
#   cmake -S . -B build && cmake --build build
#
# Targets: pp_output_ism_static (libpp_output_ism.a), pp_output_ism_shared (libpp_output_ism.so), pp_output_ism_example.
# As a subproject: add_subdirectory(<this dir>) and link pp_output_ism_static.
cmake_minimum_required(VERSION 3.13)
project(pp_output_ism LANGUAGES C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O2")

add_library(pp_output_ism_objects OBJECT pp_output_ism.c pp_output_ism_law.c)
set_target_properties(pp_output_ism_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(pp_output_ism_objects PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # ISO C99, every warning an error; no FMA contraction, so the C rounds as the CasADi
  # Function does (the equality tests compare to 1e-12).
  target_compile_options(pp_output_ism_objects PRIVATE -pedantic -Wall -Wextra -Werror -ffp-contract=off)
  # Relaxed for the CasADi-generated file only: its functions keep CasADi's uniform
  # signature (arg, res, iw, w, mem) and leave iw, w and mem unused.
  set_source_files_properties(pp_output_ism_law.c PROPERTIES COMPILE_OPTIONS "-Wno-unused-parameter")
endif()

find_library(MATH_LIBRARY m)

add_library(pp_output_ism_static STATIC $<TARGET_OBJECTS:pp_output_ism_objects>)
add_library(pp_output_ism_shared SHARED $<TARGET_OBJECTS:pp_output_ism_objects>)
foreach(lib pp_output_ism_static pp_output_ism_shared)
  set_target_properties(${lib} PROPERTIES OUTPUT_NAME pp_output_ism)
  target_include_directories(${lib} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  if(MATH_LIBRARY)
    target_link_libraries(${lib} PUBLIC ${MATH_LIBRARY})
  endif()
endforeach()

add_executable(pp_output_ism_example main.c)
target_link_libraries(pp_output_ism_example PRIVATE pp_output_ism_static)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(pp_output_ism_example PRIVATE -pedantic -Wall -Wextra -Werror)
endif()
