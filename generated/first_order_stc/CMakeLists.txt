# CMake build of the generated controller first_order_stc (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/first_order_stc) and target_link_libraries(app PRIVATE mpcgen::first_order_stc);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: FIRST_ORDER_STC_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(first_order_stc C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_first_order_stc_top ON)
else()
  set(_first_order_stc_top OFF)
endif()
option(FIRST_ORDER_STC_BUILD_DEMO "Build the demo executable first_order_stc_demo" ${_first_order_stc_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_first_order_stc_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_first_order_stc_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_first_order_stc_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _first_order_stc_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

add_library(first_order_stc STATIC src/first_order_stc.c src/first_order_stc_data.c)
add_library(mpcgen::first_order_stc ALIAS first_order_stc)
set_target_properties(first_order_stc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/first_order_stc.h;include/first_order_stc_config.h")
target_include_directories(first_order_stc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(first_order_stc PRIVATE ${_first_order_stc_warnings})
if(MPCGEN_LINK_LIBM)
  target_link_libraries(first_order_stc PUBLIC m)
endif()
install(TARGETS first_order_stc ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(FIRST_ORDER_STC_BUILD_DEMO)
  add_executable(first_order_stc_demo example/main.c)
  set_target_properties(first_order_stc_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(first_order_stc_demo PRIVATE ${_first_order_stc_warnings})
  target_link_libraries(first_order_stc_demo PRIVATE first_order_stc)
endif()
