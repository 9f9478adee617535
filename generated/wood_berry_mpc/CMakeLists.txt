# CMake build of the generated controller wood_berry_mpc (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/wood_berry_mpc) and target_link_libraries(app PRIVATE mpcgen::wood_berry_mpc);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: WOOD_BERRY_MPC_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(wood_berry_mpc C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_wood_berry_mpc_top ON)
else()
  set(_wood_berry_mpc_top OFF)
endif()
option(WOOD_BERRY_MPC_BUILD_DEMO "Build the demo executable wood_berry_mpc_demo" ${_wood_berry_mpc_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_wood_berry_mpc_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_wood_berry_mpc_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_wood_berry_mpc_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _wood_berry_mpc_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

# mpcgen's QP solver: one target per precision, created by the first controller that needs it and shared by
# every other controller of the project (the sources are the same in every folder of one precision)
if(NOT TARGET mpcgen_qp_double)
  add_library(mpcgen_qp_double STATIC src/mpcgen_qp.c)
  set_target_properties(mpcgen_qp_double PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(mpcgen_qp_double PRIVATE ${_wood_berry_mpc_warnings})
  if(MPCGEN_LINK_LIBM)
    target_link_libraries(mpcgen_qp_double PUBLIC m)
  endif()
  install(TARGETS mpcgen_qp_double ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

add_library(wood_berry_mpc STATIC src/wood_berry_mpc.c src/wood_berry_mpc_data.c)
add_library(mpcgen::wood_berry_mpc ALIAS wood_berry_mpc)
set_target_properties(wood_berry_mpc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/wood_berry_mpc.h;include/wood_berry_mpc_config.h")
target_include_directories(wood_berry_mpc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(wood_berry_mpc PRIVATE ${_wood_berry_mpc_warnings})
target_link_libraries(wood_berry_mpc PUBLIC mpcgen_qp_double)
if(MPCGEN_LINK_LIBM)
  target_link_libraries(wood_berry_mpc PUBLIC m)
endif()
install(TARGETS wood_berry_mpc ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(WOOD_BERRY_MPC_BUILD_DEMO)
  add_executable(wood_berry_mpc_demo example/main.c)
  set_target_properties(wood_berry_mpc_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(wood_berry_mpc_demo PRIVATE ${_wood_berry_mpc_warnings})
  target_link_libraries(wood_berry_mpc_demo PRIVATE wood_berry_mpc)
endif()
