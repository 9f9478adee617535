# CMake build of the generated controller maglev_pd_step (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/maglev_pd_step) and target_link_libraries(app PRIVATE mpcgen::maglev_pd_step);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: MAGLEV_PD_STEP_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(maglev_pd_step C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_maglev_pd_step_top ON)
else()
  set(_maglev_pd_step_top OFF)
endif()
option(MAGLEV_PD_STEP_BUILD_DEMO "Build the demo executable maglev_pd_step_demo" ${_maglev_pd_step_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_maglev_pd_step_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_maglev_pd_step_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_maglev_pd_step_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _maglev_pd_step_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

add_library(maglev_pd_step STATIC src/maglev_pd_step.c src/maglev_pd_step_data.c)
add_library(mpcgen::maglev_pd_step ALIAS maglev_pd_step)
set_target_properties(maglev_pd_step PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/maglev_pd_step.h;include/maglev_pd_step_config.h")
target_include_directories(maglev_pd_step PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(maglev_pd_step PRIVATE ${_maglev_pd_step_warnings})
install(TARGETS maglev_pd_step ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(MAGLEV_PD_STEP_BUILD_DEMO)
  add_executable(maglev_pd_step_demo example/main.c)
  set_target_properties(maglev_pd_step_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(maglev_pd_step_demo PRIVATE ${_maglev_pd_step_warnings})
  target_link_libraries(maglev_pd_step_demo PRIVATE maglev_pd_step)
endif()
