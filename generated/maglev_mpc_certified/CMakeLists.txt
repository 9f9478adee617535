# CMake build of the generated controller maglev_mpc_certified (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/maglev_mpc_certified) and target_link_libraries(app PRIVATE mpcgen::maglev_mpc_certified);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: MAGLEV_MPC_CERTIFIED_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(maglev_mpc_certified C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_maglev_mpc_certified_top ON)
else()
  set(_maglev_mpc_certified_top OFF)
endif()
option(MAGLEV_MPC_CERTIFIED_BUILD_DEMO "Build the demo executable maglev_mpc_certified_demo" ${_maglev_mpc_certified_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_maglev_mpc_certified_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_maglev_mpc_certified_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_maglev_mpc_certified_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _maglev_mpc_certified_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

# mpcgen's QP solver: one target per precision, created by the first controller that needs it and shared by
# every other controller of the project (the sources are the same in every folder of one precision)
if(NOT TARGET mpcgen_qp_double)
  add_library(mpcgen_qp_double STATIC src/mpcgen_qp.c)
  set_target_properties(mpcgen_qp_double PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(mpcgen_qp_double PRIVATE ${_maglev_mpc_certified_warnings})
  if(MPCGEN_LINK_LIBM)
    target_link_libraries(mpcgen_qp_double PUBLIC m)
  endif()
  install(TARGETS mpcgen_qp_double ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

add_library(maglev_mpc_certified STATIC src/maglev_mpc_certified.c src/maglev_mpc_certified_data.c)
add_library(mpcgen::maglev_mpc_certified ALIAS maglev_mpc_certified)
set_target_properties(maglev_mpc_certified PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/maglev_mpc_certified.h;include/maglev_mpc_certified_config.h")
target_include_directories(maglev_mpc_certified PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(maglev_mpc_certified PRIVATE ${_maglev_mpc_certified_warnings})
target_link_libraries(maglev_mpc_certified PUBLIC mpcgen_qp_double)
if(MPCGEN_LINK_LIBM)
  target_link_libraries(maglev_mpc_certified PUBLIC m)
endif()
install(TARGETS maglev_mpc_certified ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(MAGLEV_MPC_CERTIFIED_BUILD_DEMO)
  add_executable(maglev_mpc_certified_demo example/main.c)
  set_target_properties(maglev_mpc_certified_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(maglev_mpc_certified_demo PRIVATE ${_maglev_mpc_certified_warnings})
  target_link_libraries(maglev_mpc_certified_demo PRIVATE maglev_mpc_certified)
endif()
