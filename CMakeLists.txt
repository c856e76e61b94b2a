# Host build of the C parts (core, plant, SIL) and their unit tests (CTest + cmocka).
# Cross builds for the microcontrollers are in tools/size.sh and firmware/Makefile.
cmake_minimum_required(VERSION 3.20)
project(mecanav C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(MN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
add_compile_options(-Wall -Wextra -Werror -Wshadow -Wdouble-promotion -Wno-error=double-promotion)
if(MN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Libraries: every .c file under a layer's src/ is part of it (helpers add files, not build lines).
file(GLOB MN_CORE_SRC CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/core/src/*.c)
add_library(mecanav_core STATIC ${MN_CORE_SRC})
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
