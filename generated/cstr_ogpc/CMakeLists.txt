# CMake build of the generated controller cstr_ogpc (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/cstr_ogpc) and target_link_libraries(app PRIVATE mpcgen::cstr_ogpc);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: CSTR_OGPC_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(cstr_ogpc C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_cstr_ogpc_top ON)
else()
  set(_cstr_ogpc_top OFF)
endif()
option(CSTR_OGPC_BUILD_DEMO "Build the demo executable cstr_ogpc_demo" ${_cstr_ogpc_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_cstr_ogpc_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_cstr_ogpc_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_cstr_ogpc_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _cstr_ogpc_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

# mpcgen's QP solver: one target per precision, created by the first controller that needs it and shared by
# every other controller of the project (the sources are the same in every folder of one precision)
if(NOT TARGET mpcgen_qp_double)
  add_library(mpcgen_qp_double STATIC src/mpcgen_qp.c)
  set_target_properties(mpcgen_qp_double PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(mpcgen_qp_double PRIVATE ${_cstr_ogpc_warnings})
  if(MPCGEN_LINK_LIBM)
    target_link_libraries(mpcgen_qp_double PUBLIC m)
  endif()
  install(TARGETS mpcgen_qp_double ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

add_library(cstr_ogpc STATIC src/cstr_ogpc.c src/cstr_ogpc_data.c)
add_library(mpcgen::cstr_ogpc ALIAS cstr_ogpc)
set_target_properties(cstr_ogpc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/cstr_ogpc.h;include/cstr_ogpc_config.h")
target_include_directories(cstr_ogpc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(cstr_ogpc PRIVATE ${_cstr_ogpc_warnings})
target_link_libraries(cstr_ogpc PUBLIC mpcgen_qp_double)
if(MPCGEN_LINK_LIBM)
  target_link_libraries(cstr_ogpc PUBLIC m)
endif()
install(TARGETS cstr_ogpc ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(CSTR_OGPC_BUILD_DEMO)
  add_executable(cstr_ogpc_demo example/main.c)
  set_target_properties(cstr_ogpc_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(cstr_ogpc_demo PRIVATE ${_cstr_ogpc_warnings})
  target_link_libraries(cstr_ogpc_demo PRIVATE cstr_ogpc)
endif()
