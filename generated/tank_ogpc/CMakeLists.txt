# CMake build of the generated controller tank_ogpc (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/tank_ogpc) and target_link_libraries(app PRIVATE mpcgen::tank_ogpc);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: TANK_OGPC_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(tank_ogpc C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_tank_ogpc_top ON)
else()
  set(_tank_ogpc_top OFF)
endif()
option(TANK_OGPC_BUILD_DEMO "Build the demo executable tank_ogpc_demo" ${_tank_ogpc_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_tank_ogpc_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_tank_ogpc_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_tank_ogpc_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _tank_ogpc_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

add_library(tank_ogpc STATIC src/tank_ogpc.c src/tank_ogpc_data.c)
add_library(mpcgen::tank_ogpc ALIAS tank_ogpc)
set_target_properties(tank_ogpc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/tank_ogpc.h;include/tank_ogpc_config.h")
target_include_directories(tank_ogpc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(tank_ogpc PRIVATE ${_tank_ogpc_warnings})
install(TARGETS tank_ogpc ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(TANK_OGPC_BUILD_DEMO)
  add_executable(tank_ogpc_demo example/main.c)
  set_target_properties(tank_ogpc_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(tank_ogpc_demo PRIVATE ${_tank_ogpc_warnings})
  target_link_libraries(tank_ogpc_demo PRIVATE tank_ogpc)
endif()
