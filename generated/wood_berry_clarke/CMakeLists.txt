# CMake build of the generated controller wood_berry_clarke (mpcgen 0.1.0).
#
# Standalone: cmake -S . -B build && cmake --build build   (the library and the demo)
# In a firmware: add_subdirectory(path/to/wood_berry_clarke) and target_link_libraries(app PRIVATE mpcgen::wood_berry_clarke);
# with a cross toolchain file (e.g. arm-none-eabi-gcc) the demo is left out and warnings are not errors.
# Options: WOOD_BERRY_CLARKE_BUILD_DEMO (on when this folder is the top-level project), MPCGEN_WARNINGS_AS_ERRORS (the
# same), MPCGEN_LINK_LIBM (on unless MSVC, whose C library has the math functions).
cmake_minimum_required(VERSION 3.13)
project(wood_berry_clarke C)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_wood_berry_clarke_top ON)
else()
  set(_wood_berry_clarke_top OFF)
endif()
option(WOOD_BERRY_CLARKE_BUILD_DEMO "Build the demo executable wood_berry_clarke_demo" ${_wood_berry_clarke_top})
option(MPCGEN_WARNINGS_AS_ERRORS "Compile mpcgen's generated C with -Werror" ${_wood_berry_clarke_top})
if(MSVC)
  option(MPCGEN_LINK_LIBM "Link the math library m" OFF)
else()
  option(MPCGEN_LINK_LIBM "Link the math library m" ON)
endif()
set(_wood_berry_clarke_warnings "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(_wood_berry_clarke_warnings -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wfloat-equal)
  if(MPCGEN_WARNINGS_AS_ERRORS)
    list(APPEND _wood_berry_clarke_warnings -Werror)
  endif()
endif()
include(GNUInstallDirs)

add_library(wood_berry_clarke STATIC src/wood_berry_clarke.c src/wood_berry_clarke_data.c)
add_library(mpcgen::wood_berry_clarke ALIAS wood_berry_clarke)
set_target_properties(wood_berry_clarke PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER "include/wood_berry_clarke.h;include/wood_berry_clarke_config.h")
target_include_directories(wood_berry_clarke PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_compile_options(wood_berry_clarke PRIVATE ${_wood_berry_clarke_warnings})
install(TARGETS wood_berry_clarke ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(WOOD_BERRY_CLARKE_BUILD_DEMO)
  add_executable(wood_berry_clarke_demo example/main.c)
  set_target_properties(wood_berry_clarke_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(wood_berry_clarke_demo PRIVATE ${_wood_berry_clarke_warnings})
  target_link_libraries(wood_berry_clarke_demo PRIVATE wood_berry_clarke)
endif()
