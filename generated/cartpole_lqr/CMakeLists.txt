# CMake build of the generated controller cartpole_lqr (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/cartpole_lqr) and target_link_libraries(app PRIVATE mpcgen::cartpole_lqr);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: CARTPOLE_LQR_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(cartpole_lqr C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_cartpole_lqr_top ON)
else()
  set(_cartpole_lqr_top OFF)
endif()
option(CARTPOLE_LQR_BUILD_DEMO "Build the demo executable cartpole_lqr_demo" ${_cartpole_lqr_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_cartpole_lqr_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_cartpole_lqr_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_cartpole_lqr_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _cartpole_lqr_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

add_library(cartpole_lqr STATIC src/cartpole_lqr.c src/cartpole_lqr_data.c)
add_library(mpcgen::cartpole_lqr ALIAS cartpole_lqr)
set_target_properties(cartpole_lqr PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/cartpole_lqr.h;include/cartpole_lqr_config.h")
target_include_directories(cartpole_lqr PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(cartpole_lqr PRIVATE ${_cartpole_lqr_warnings})
install(TARGETS cartpole_lqr ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(CARTPOLE_LQR_BUILD_DEMO)
  add_executable(cartpole_lqr_demo example/main.c)
  set_target_properties(cartpole_lqr_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(cartpole_lqr_demo PRIVATE ${_cartpole_lqr_warnings})
  target_link_libraries(cartpole_lqr_demo PRIVATE cartpole_lqr)
endif()
