# CMake build of the generated controller tank_clarke_constrained (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/tank_clarke_constrained) and target_link_libraries(app PRIVATE mpcgen::tank_clarke_constrained);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: TANK_CLARKE_CONSTRAINED_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(tank_clarke_constrained C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_tank_clarke_constrained_top ON)
else()
  set(_tank_clarke_constrained_top OFF)
endif()
option(TANK_CLARKE_CONSTRAINED_BUILD_DEMO "Build the demo executable tank_clarke_constrained_demo" ${_tank_clarke_constrained_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_tank_clarke_constrained_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_tank_clarke_constrained_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_tank_clarke_constrained_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _tank_clarke_constrained_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

# mpcgen's QP solver: one target per precision, created by the first controller that needs it and shared by
# every other controller of the project (the sources are the same in every folder of one precision)
if(NOT TARGET mpcgen_qp_double)
  add_library(mpcgen_qp_double STATIC src/mpcgen_qp.c)
  set_target_properties(mpcgen_qp_double PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(mpcgen_qp_double PRIVATE ${_tank_clarke_constrained_warnings})
  if(MPCGEN_LINK_LIBM)
    target_link_libraries(mpcgen_qp_double PUBLIC m)
  endif()
  install(TARGETS mpcgen_qp_double ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

add_library(tank_clarke_constrained STATIC src/tank_clarke_constrained.c src/tank_clarke_constrained_data.c)
add_library(mpcgen::tank_clarke_constrained ALIAS tank_clarke_constrained)
set_target_properties(tank_clarke_constrained PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/tank_clarke_constrained.h;include/tank_clarke_constrained_config.h")
target_include_directories(tank_clarke_constrained PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(tank_clarke_constrained PRIVATE ${_tank_clarke_constrained_warnings})
target_link_libraries(tank_clarke_constrained PUBLIC mpcgen_qp_double)
if(MPCGEN_LINK_LIBM)
  target_link_libraries(tank_clarke_constrained PUBLIC m)
endif()
install(TARGETS tank_clarke_constrained ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(TANK_CLARKE_CONSTRAINED_BUILD_DEMO)
  add_executable(tank_clarke_constrained_demo example/main.c)
  set_target_properties(tank_clarke_constrained_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(tank_clarke_constrained_demo PRIVATE ${_tank_clarke_constrained_warnings})
  target_link_libraries(tank_clarke_constrained_demo PRIVATE tank_clarke_constrained)
endif()
