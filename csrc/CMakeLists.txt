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
# rt/ (the real-time executor, I/O drivers, HIL server) needs POSIX threads and
# sockets: it is a library of its own, so the core stays free of them.
file(GLOB_RECURSE EHA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.c)
list(FILTER EHA_SOURCES EXCLUDE REGEX "/src/rt/")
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

if(UNIX)
  find_package(Threads REQUIRED)
  file(GLOB EHA_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/rt/*.c)
  add_library(eharuntime_rt ${EHA_RT_SOURCES})
  target_link_libraries(eharuntime_rt PUBLIC eharuntime Threads::Threads)
  target_compile_options(eharuntime_rt PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    -Wconversion -Wno-sign-conversion -Werror)
  # The Comedi driver is built when comedilib is installed (libcomedi-dev).
  find_path(COMEDI_INCLUDE_DIR comedilib.h)
  find_library(COMEDI_LIB comedi)
  if(COMEDI_INCLUDE_DIR AND COMEDI_LIB)
    target_compile_definitions(eharuntime_rt PRIVATE EHA_HAVE_COMEDI=1)
    target_include_directories(eharuntime_rt PRIVATE ${COMEDI_INCLUDE_DIR})
    target_link_libraries(eharuntime_rt PUBLIC ${COMEDI_LIB})
    message(STATUS "comedilib found: building the Comedi I/O driver")
  else()
    message(STATUS "comedilib not found: the Comedi I/O driver reports itself unavailable")
  endif()
  find_library(RT_LIB rt)
  if(RT_LIB)
    target_link_libraries(eharuntime_rt PUBLIC ${RT_LIB})
  endif()
  # The standalone real-time program (no Python needed on the rig's computer).
  add_executable(eharun ${CMAKE_CURRENT_SOURCE_DIR}/apps/eharun.c)
  target_link_libraries(eharun PRIVATE eharuntime_rt)
  target_compile_options(eharun PRIVATE -Wall -Wextra -Wpedantic -Werror)
  if(EHA_SPEC_HEADER)
    # cmake -DEHA_SPEC_HEADER=/path/dsmc_config.h -DEHA_SPEC_SYMBOL=EHA_CONFIG_DSMC
    target_compile_definitions(eharun PRIVATE EHA_SPEC_HEADER="${EHA_SPEC_HEADER}"
      EHA_SPEC_SYMBOL=${EHA_SPEC_SYMBOL})
  endif()
endif()

if(EHA_BUILD_TESTS)
  enable_testing()
  file(GLOB EHA_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.c)
  foreach(test_src ${EHA_TESTS})
    get_filename_component(test_name ${test_src} NAME_WE)
    add_executable(${test_name} ${test_src})
    if(test_name MATCHES "^test_rt")
      target_link_libraries(${test_name} PRIVATE eharuntime_rt)
    else()
      target_link_libraries(${test_name} PRIVATE eharuntime)
    endif()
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
