# Host build of the C parts (core, plant, SIL) and their unit tests (CTest + cmocka).
# Cross builds for the microcontrollers are in tools/size.sh and firmware/Makefile; every route
# that compiles the core takes its sources and warnings from core/sources.txt, core/warnings.txt.
cmake_minimum_required(VERSION 3.20)
project(mecanav C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(MN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The core's one build definition (core/core.mk): its sources and its warnings, one per line in
# core/sources.txt and core/warnings.txt. The other parts built here (plant, SIL, tests, benches)
# get the same warnings, a float promoted to double excepted from -Werror (the tests include
# firmware headers written for avr-gcc, where double is float).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_SOURCE_DIR}/core/sources.txt ${CMAKE_SOURCE_DIR}/core/warnings.txt)
file(STRINGS ${CMAKE_SOURCE_DIR}/core/warnings.txt MN_CORE_WARN)
file(STRINGS ${CMAKE_SOURCE_DIR}/core/sources.txt MN_CORE_NAMES)
if(MN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Libraries: the core's files are listed in core/sources.txt (a file in core/src that the list
# lacks, or a listed file that does not exist, stops here with its name); every .c file under the
# other layers' src/ is part of them.
list(TRANSFORM MN_CORE_NAMES PREPEND ${CMAKE_SOURCE_DIR}/core/src/ OUTPUT_VARIABLE MN_CORE_SRC)
file(GLOB MN_CORE_FOUND CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/core/src/*.c)
set(MN_CORE_UNLISTED ${MN_CORE_FOUND})
list(REMOVE_ITEM MN_CORE_UNLISTED ${MN_CORE_SRC})
set(MN_CORE_MISSING ${MN_CORE_SRC})
list(REMOVE_ITEM MN_CORE_MISSING ${MN_CORE_FOUND})
if(MN_CORE_UNLISTED OR MN_CORE_MISSING)
  message(FATAL_ERROR "core/sources.txt (the core's one source list) lacks [${MN_CORE_UNLISTED}] "
                      "and lists files that do not exist [${MN_CORE_MISSING}]")
endif()
add_library(mecanav_core STATIC ${MN_CORE_SRC})
target_compile_options(mecanav_core PRIVATE ${MN_CORE_WARN})
add_compile_options(${MN_CORE_WARN} -Wno-error=double-promotion) # every target after the core
target_include_directories(mecanav_core PUBLIC ${CMAKE_SOURCE_DIR}/core/include)
target_link_libraries(mecanav_core PUBLIC m)

file(GLOB MN_PLANT_SRC CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/plant/src/*.c)
if(MN_PLANT_SRC)
  add_library(mecanav_plant STATIC ${MN_PLANT_SRC})
  target_include_directories(mecanav_plant PUBLIC ${CMAKE_SOURCE_DIR}/plant/include)
  target_link_libraries(mecanav_plant PUBLIC mecanav_core m)
endif()

file(GLOB MN_SIL_SRC CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/sil/src/*.c)
if(MN_SIL_SRC)
  add_library(mecanav_sil STATIC ${MN_SIL_SRC})
  target_include_directories(mecanav_sil PUBLIC ${CMAKE_SOURCE_DIR}/sil/include)
  target_link_libraries(mecanav_sil PUBLIC mecanav_plant mecanav_core m)
endif()

# Unit tests: tests/c/<layer>/test_*.c, one executable and one CTest test each, linked with
# cmocka and every library that exists.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
enable_testing()
set(MN_ALL_LIBS mecanav_core)
if(TARGET mecanav_plant)
  list(APPEND MN_ALL_LIBS mecanav_plant)
endif()
if(TARGET mecanav_sil)
  list(APPEND MN_ALL_LIBS mecanav_sil)
endif()
file(GLOB_RECURSE MN_TESTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/c/*/test_*.c)
foreach(test_src ${MN_TESTS})
  get_filename_component(test_name ${test_src} NAME_WE)
  get_filename_component(test_dir ${test_src} DIRECTORY)
  get_filename_component(layer ${test_dir} NAME)
  set(target ${layer}_${test_name})
  add_executable(${target} ${test_src})
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/core/src ${CMAKE_SOURCE_DIR}/tests/c)
  if(target STREQUAL "core_test_pid_q" OR target STREQUAL "sil_test_firmware_gains")
    # the slave's speed unit and gains (firmware/slave/slave_config.h, which includes hal/pins.h);
    # the master's gains and limits (firmware/master/master_config.h)
    target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/hal/include ${CMAKE_SOURCE_DIR}/firmware/slave
                               ${CMAKE_SOURCE_DIR}/firmware/master)
  endif()
  target_link_libraries(${target} PRIVATE ${MN_ALL_LIBS} PkgConfig::CMOCKA m)
  add_test(NAME ${target} COMMAND ${target})
endforeach()

# Host benchmarks: bench/c/*.c, built (not run) by the host build; `make bench` runs them.
file(GLOB MN_BENCH CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/c/*.c)
foreach(bench_src ${MN_BENCH})
  get_filename_component(bench_name ${bench_src} NAME_WE)
  add_executable(bench_${bench_name} ${bench_src})
  target_include_directories(bench_${bench_name} PRIVATE ${CMAKE_SOURCE_DIR}/core/src)
  target_link_libraries(bench_${bench_name} PRIVATE ${MN_ALL_LIBS} m)
endforeach()
# The plant bench's JSON output, which the benchmark report reads (not under the sanitizers: the
# bench times 40 s of simulation).
if(TARGET bench_bench_plant AND NOT MN_SANITIZE)
  add_test(NAME bench_plant_json COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:bench_bench_plant>
           -DOUT=${CMAKE_BINARY_DIR}/bench_plant_test.json -P ${CMAKE_SOURCE_DIR}/tests/c/check_bench_plant_json.cmake)
endif()
