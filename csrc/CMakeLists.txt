cmake_minimum_required(VERSION 3.15)
# The version is written once, in include/eha/common.h (the Python package reads it too).
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/eha/common.h EHA_VERSION_LINE
  REGEX "^#define EHA_VERSION \"[0-9]+\\.[0-9]+\\.[0-9]+\"")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" EHA_VERSION "${EHA_VERSION_LINE}")
project(eharuntime VERSION ${EHA_VERSION} LANGUAGES C)

# The run-time library of ehatrack: C99, no heap, no globals.
#
# Targets: eharuntime (the core: controller blocks, plants, runner; plain C99, builds on any
# platform with a C compiler, embedded targets included), eharuntime_rt (the real-time executor,
# I/O drivers and HIL server: POSIX threads, sockets and clocks, so Linux and other POSIX
# systems only), eharun (the standalone real-time program), and with EHA_PYTHON_MODULE the one
# shared library the Python package loads with ctypes (core and real time together).
option(EHA_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(EHA_BUILD_TESTS "Build the C tests" ON)
option(EHA_WERROR "Treat compiler warnings as errors (make test and CI; off for users)" OFF)
option(EHA_C_LIBRARY "Build and install the C library, its headers, CMake/pkg-config files and eharun" ON)
option(EHA_PYTHON_MODULE "Build the shared library of the Python package (pip install builds this)" OFF)
# The real-time part uses clock_nanosleep on CLOCK_MONOTONIC, SCHED_FIFO, mlockall and POSIX
# threads and sockets: Linux.  Elsewhere (macOS, Windows) the core is built alone.
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  set(EHA_RT_DEFAULT ON)
else()
  set(EHA_RT_DEFAULT OFF)
endif()
option(EHA_RT "Build the real-time part (rt/: executor, I/O drivers, HIL server, eharun)" ${EHA_RT_DEFAULT})

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
include(GNUInstallDirs)

# One set of flags for every target: the warnings, errors with EHA_WERROR, and -O2 in Release
# builds (measured on the closed-loop runner: -O3's larger code is slower, not faster).
if(MSVC)
  set(EHA_WARNINGS /W4)
  set(EHA_WARNINGS_AS_ERRORS /WX)
else()
  set(EHA_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
  set(EHA_WARNINGS_AS_ERRORS -Werror)
endif()
function(eha_flags target)
  target_compile_options(${target} PRIVATE ${ARGN})
  if(NOT MSVC)
    target_compile_options(${target} PRIVATE $<$<CONFIG:Release>:-O2>)
    # The same arithmetic on every path and target: no fused multiply-adds the source does not
    # write (host, batched lanes, a Cortex-M build alike); sqrt/floor inline (errno unused); no
    # trapping math, so that selects over the batched runner's lanes vectorise (IEEE results
    # are the same: only exception flags, which nothing reads, may differ).
    target_compile_options(${target} PRIVATE -ffp-contract=off -fno-math-errno -fno-trapping-math)
  endif()
  if(EHA_WERROR)
    target_compile_options(${target} PRIVATE ${EHA_WARNINGS_AS_ERRORS})
  endif()
endfunction()

# One folder per stage: common/ (shared helpers), control/ (the controller
# blocks and their chain), plant/ (linear plant, twin), run/ (closed-loop runner).
# rt/ (the real-time executor, I/O drivers, HIL server) needs POSIX threads and
# sockets: it is a library of its own, so the core stays free of them.
file(GLOB_RECURSE EHA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.c)
list(FILTER EHA_SOURCES EXCLUDE REGEX "/src/rt/")
file(GLOB EHA_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/rt/*.c)
set(EHA_INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
find_library(MATH_LIB m)
if(EHA_RT)
  find_package(Threads REQUIRED)
  # The Comedi driver is built when comedilib is installed (libcomedi-dev).
  find_path(COMEDI_INCLUDE_DIR comedilib.h)
  find_library(COMEDI_LIB comedi)
  if(COMEDI_INCLUDE_DIR AND COMEDI_LIB)
    set(EHA_HAVE_COMEDI ON)
    message(STATUS "comedilib found: building the Comedi I/O driver")
  else()
    set(EHA_HAVE_COMEDI OFF)
    message(STATUS "comedilib not found: the Comedi I/O driver reports itself unavailable")
  endif()
  # clock_nanosleep is in libc since glibc 2.17 (and 2.34 emptied librt); older systems need -lrt.
  include(CheckSymbolExists)
  set(CMAKE_REQUIRED_DEFINITIONS -D_POSIX_C_SOURCE=200809L)
  check_symbol_exists(clock_nanosleep time.h EHA_CLOCK_NANOSLEEP_IN_LIBC)
  unset(CMAKE_REQUIRED_DEFINITIONS)
  if(NOT EHA_CLOCK_NANOSLEEP_IN_LIBC)
    find_library(RT_LIB rt)
  endif()
endif()

# What the real-time part needs, for either library that holds it.
function(eha_rt_dependencies target)
  target_link_libraries(${target} PUBLIC Threads::Threads)
  if(EHA_HAVE_COMEDI)
    target_compile_definitions(${target} PRIVATE EHA_HAVE_COMEDI=1)
    target_include_directories(${target} PRIVATE ${COMEDI_INCLUDE_DIR})
    target_link_libraries(${target} PUBLIC $<BUILD_INTERFACE:${COMEDI_LIB}> $<INSTALL_INTERFACE:comedi>)
  endif()
  if(RT_LIB)
    target_link_libraries(${target} PUBLIC $<BUILD_INTERFACE:${RT_LIB}> $<INSTALL_INTERFACE:rt>)
  endif()
endfunction()

if(EHA_SANITIZE)
  set(EHA_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
endif()

if(EHA_C_LIBRARY)
  add_library(eharuntime ${EHA_SOURCES})
  add_library(ehatrack::eharuntime ALIAS eharuntime)
  set_target_properties(eharuntime PROPERTIES POSITION_INDEPENDENT_CODE ON
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  target_include_directories(eharuntime PUBLIC $<BUILD_INTERFACE:${EHA_INCLUDE}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  eha_flags(eharuntime ${EHA_WARNINGS})
  if(MATH_LIB)
    target_link_libraries(eharuntime PUBLIC m)
  endif()
  if(EHA_SANITIZE)
    target_compile_options(eharuntime PUBLIC ${EHA_SAN_FLAGS})
    target_link_options(eharuntime PUBLIC ${EHA_SAN_FLAGS})
  endif()
  set(EHA_INSTALL_TARGETS eharuntime)

  if(EHA_RT)
    add_library(eharuntime_rt ${EHA_RT_SOURCES})
    add_library(ehatrack::eharuntime_rt ALIAS eharuntime_rt)
    set_target_properties(eharuntime_rt PROPERTIES POSITION_INDEPENDENT_CODE ON
      VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
    target_link_libraries(eharuntime_rt PUBLIC eharuntime)
    eha_rt_dependencies(eharuntime_rt)
    eha_flags(eharuntime_rt ${EHA_WARNINGS})
    # The standalone real-time program (no Python needed on the rig's computer).
    add_executable(eharun ${CMAKE_CURRENT_SOURCE_DIR}/apps/eharun.c)
    target_link_libraries(eharun PRIVATE eharuntime_rt)
    eha_flags(eharun -Wall -Wextra -Wpedantic)
    if(EHA_SPEC_HEADER)
      # cmake -DEHA_SPEC_HEADER=/path/dsmc_config.h -DEHA_SPEC_SYMBOL=EHA_CONFIG_DSMC
      target_compile_definitions(eharun PRIVATE EHA_SPEC_HEADER="${EHA_SPEC_HEADER}"
        EHA_SPEC_SYMBOL=${EHA_SPEC_SYMBOL})
    endif()
    list(APPEND EHA_INSTALL_TARGETS eharuntime_rt eharun)
  endif()
  include(cmake/install.cmake)
endif()

if(EHA_PYTHON_MODULE)
  # The library the Python package loads with ctypes: core and real time in one file, built with
  # link-time optimisation and without semantic interposition, so that the compiler inlines the
  # blocks into the runner across files (about 25 % off the closed-loop step).  It has no Python
  # API, so it does not depend on the Python version (the wheel is py3-none).
  if(EHA_RT)
    add_library(ehatrack_python SHARED ${EHA_SOURCES} ${EHA_RT_SOURCES})
  else()
    add_library(ehatrack_python SHARED ${EHA_SOURCES})
  endif()
  # _eharuntime.so / .dylib / .dll (the names runtime/binding.py looks for); every function exported
  set_target_properties(ehatrack_python PROPERTIES OUTPUT_NAME _eharuntime PREFIX "" WINDOWS_EXPORT_ALL_SYMBOLS ON)
  target_include_directories(ehatrack_python PRIVATE ${EHA_INCLUDE} ${CMAKE_CURRENT_SOURCE_DIR}/src)
  eha_flags(ehatrack_python ${EHA_WARNINGS})
  include(CheckIPOSupported)
  check_ipo_supported(RESULT EHA_IPO OUTPUT EHA_IPO_MESSAGE LANGUAGES C)
  if(EHA_IPO)
    set_target_properties(ehatrack_python PROPERTIES INTERPROCEDURAL_OPTIMIZATION ON)
  else()
    message(STATUS "no link-time optimisation for the Python library: ${EHA_IPO_MESSAGE}")
  endif()
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(ehatrack_python PRIVATE -fno-semantic-interposition)
  endif()
  if(MATH_LIB)
    target_link_libraries(ehatrack_python PRIVATE m)
  endif()
  if(EHA_RT)
    eha_rt_dependencies(ehatrack_python)
  endif()
  # scikit-build-core installs into the wheel's platlib: the library goes beside binding.py, and
  # the C sources with their headers and this build into ehatrack/_csrc (ehatrack fmu compiles
  # them; a C user of the wheel finds the headers there).
  install(TARGETS ehatrack_python LIBRARY DESTINATION ehatrack/runtime COMPONENT python
    RUNTIME DESTINATION ehatrack/runtime COMPONENT python)
  foreach(dir include src fmu apps cmake targets)
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir})
      install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir} DESTINATION ehatrack/_csrc COMPONENT python)
    endif()
  endforeach()
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt DESTINATION ehatrack/_csrc COMPONENT python)
endif()

if(EHA_BUILD_TESTS AND EHA_C_LIBRARY)
  enable_testing()
  file(GLOB EHA_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.c)
  foreach(test_src ${EHA_TESTS})
    get_filename_component(test_name ${test_src} NAME_WE)
    if(test_name MATCHES "^test_rt" AND NOT EHA_RT)
      continue()
    endif()
    add_executable(${test_name} ${test_src})
    if(test_name MATCHES "^test_rt")
      target_link_libraries(${test_name} PRIVATE eharuntime_rt)
    else()
      target_link_libraries(${test_name} PRIVATE eharuntime)
    endif()
    target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    eha_flags(${test_name} -Wall -Wextra)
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
  eha_flags(fuzz_init -Wall -Wextra)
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
