# A C program that links the installed ehatrack library:
#   cmake --install BUILD --prefix PREFIX                       (the library, from csrc/)
#   ehatrack export spec.toml -o dsmc_config.h
#   cmake -S examples/c -B b -DCMAKE_PREFIX_PATH=PREFIX -DEHA_SPEC_HEADER=$PWD/dsmc_config.h
#   cmake --build b && b/track reference.txt
cmake_minimum_required(VERSION 3.15)
project(ehatrack_track LANGUAGES C)

find_package(ehatrack 0.1 REQUIRED)
set(EHA_SPEC_HEADER "" CACHE FILEPATH "header written by ehatrack export")
set(EHA_SPEC_SYMBOL EHA_CONFIG_DSMC CACHE STRING "the config's name in it")

add_executable(track track.c)
target_link_libraries(track PRIVATE ehatrack::eharuntime)
target_compile_definitions(track PRIVATE EHA_SPEC_HEADER="${EHA_SPEC_HEADER}" EHA_SPEC_SYMBOL=${EHA_SPEC_SYMBOL})
