cmake_minimum_required(VERSION 3.13)
project(eharuntime VERSION 0.1.0 LANGUAGES C)

# The run-time library of ehatrack: C99, no heap, no globals.
option(EHA_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(EHA_BUILD_TESTS "Build the C tests" ON)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# One folder per stage: common/ (shared helpers), control/ (the controller
# blocks and their chain), plant/ (linear plant, twin), run/ (closed-loop runner).
file(GLOB_RECURSE EHA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.c)
add_library(eharuntime ${EHA_SOURCES})
target_include_directories(eharuntime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(eharuntime PRIVATE -Wall -Wextra -Wpedantic -Wshadow
  -Wconversion -Wno-sign-conversion -Werror)
find_library(MATH_LIB m)
if(MATH_LIB)
  target_link_libraries(eharuntime PUBLIC ${MATH_LIB})
endif()

if(EHA_SANITIZE)
  set(EHA_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_compile_options(eharuntime PUBLIC ${EHA_SAN_FLAGS})
  target_link_options(eharuntime PUBLIC ${EHA_SAN_FLAGS})
endif()

if(EHA_BUILD_TESTS)
  enable_testing()
  file(GLOB EHA_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.c)
  foreach(test_src ${EHA_TESTS})
    get_filename_component(test_name ${test_src} NAME_WE)
    add_executable(${test_name} ${test_src})
    target_link_libraries(${test_name} PRIVATE eharuntime)
    target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    target_compile_options(${test_name} PRIVATE -Wall -Wextra -Werror)
    add_test(NAME ${test_name} COMMAND ${test_name})
  endforeach()

  # Fuzz target of the controller and twin init functions (tests/fuzz_init.c): for
  # libFuzzer with clang (-DEHA_LIBFUZZER=ON), otherwise a seeded random driver.  Both
  # replay the regression corpus; ctest gives them a small budget, CI's slow suite a
  # large one (tests/test_fuzz_c.py).
  option(EHA_LIBFUZZER "Build fuzz_init for libFuzzer (needs clang)" OFF)
  file(GLOB EHA_FUZZ_CORPUS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/corpus/fuzz_init/*)
  add_executable(fuzz_init tests/fuzz_init.c)
  target_link_libraries(fuzz_init PRIVATE eharuntime)
  target_compile_options(fuzz_init PRIVATE -Wall -Wextra -Werror)
  if(EHA_LIBFUZZER)
    target_compile_definitions(fuzz_init PRIVATE EHA_LIBFUZZER)
    target_compile_options(fuzz_init PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_init PRIVATE -fsanitize=fuzzer)
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_init_corpus)
    add_test(NAME fuzz_init COMMAND fuzz_init -runs=20000 ${CMAKE_CURRENT_BINARY_DIR}/fuzz_init_corpus
      ${CMAKE_CURRENT_SOURCE_DIR}/tests/corpus/fuzz_init)
  else()
    add_test(NAME fuzz_init COMMAND fuzz_init 20000 1 ${EHA_FUZZ_CORPUS})
  endif()
endif()
