# cortex-m4f.cmake: CMake toolchain file for an ARM Cortex-M4F (FPU: fpv4-sp-d16, hard-float ABI),
# bare metal, with the GNU Arm Embedded toolchain (arm-none-eabi-gcc + newlib).
#
#   cmake -S . -B build-m4f -DCMAKE_TOOLCHAIN_FILE=$PWD/cortex-m4f.cmake \
#         -DPP_OUTPUT_ISM_BUILD_EXAMPLE=OFF -DPP_OUTPUT_ISM_BUILD_SHARED=OFF
#   cmake --build build-m4f           # -> build-m4f/libpp_output_ism.a, link it into your firmware
#
# Another install of the toolchain: -DCORTEX_M4F_TOOLCHAIN_PREFIX=/opt/gcc-arm/bin/arm-none-eabi-
# (the prefix of gcc, ar, ...). Another Cortex-M: copy this file and change CORTEX_M4F_FLAGS.
# Debian/Ubuntu: sudo apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CORTEX_M4F_TOOLCHAIN_PREFIX "arm-none-eabi-" CACHE STRING
    "Prefix of the cross tools (arm-none-eabi-gcc, -ar, ...), optionally with their directory")
set(CORTEX_M4F_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16" CACHE STRING
    "Target flags of every compile and link")
# try_compile projects read this file again: hand them the two settings
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES CORTEX_M4F_TOOLCHAIN_PREFIX CORTEX_M4F_FLAGS)

set(CMAKE_C_COMPILER ${CORTEX_M4F_TOOLCHAIN_PREFIX}gcc)
set(CMAKE_CXX_COMPILER ${CORTEX_M4F_TOOLCHAIN_PREFIX}g++)
set(CMAKE_ASM_COMPILER ${CORTEX_M4F_TOOLCHAIN_PREFIX}gcc)
set(CMAKE_C_FLAGS_INIT "${CORTEX_M4F_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${CORTEX_M4F_FLAGS}")
set(CMAKE_ASM_FLAGS_INIT "${CORTEX_M4F_FLAGS}")

# No operating system to link a test program against: the compiler checks build a static library.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# Programs from the host, libraries and headers from the target's sysroot only.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
