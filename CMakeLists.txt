# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.22...3.25)
project(pig VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Header-only C++17 PIGDreamer: safe, privileged model-based RL on compile-time-sized models")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(PIG_BUILD_TESTS "Build the doctest suites (ctest)" ${PROJECT_IS_TOP_LEVEL})
option(PIG_BUILD_BENCH "Build pig_bench (Google Benchmark)" ${PROJECT_IS_TOP_LEVEL})
option(PIG_BUILD_TOOLS "Build the pig command-line tool" ${PROJECT_IS_TOP_LEVEL})
option(PIG_BUILD_EXAMPLES "Build the examples" ${PROJECT_IS_TOP_LEVEL})
option(PIG_NATIVE "Build our own bench/tools/examples with -O3 -march=native" ON)
option(PIG_SANITIZE "Build tests with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The pig tool: PIG_CLI_TINY_ONLY leaves out the Small preset; PIG_CLI_TINY_METHODS
# lists the methods whose Tiny models it carries (the CLI smoke tests run those);
# PIG_CLI_PAPER_METHODS those whose Paper models it carries (none by default).
option(PIG_CLI_TINY_ONLY "compile only the Tiny-preset models into the pig tool" OFF)
# PIG_CLI_SMALL_METHODS: the methods whose Small models the tool carries (all by
# default; tools/demo.sh builds the one its main job trains, a few minutes instead
# of a quarter of an hour).
set(PIG_CLI_SMALL_METHODS "all" CACHE STRING "methods whose Small models the pig tool compiles (all, or a list)")
set(PIG_CLI_TINY_METHODS "pigdreamer;safedreamer;scaffolder;distill" CACHE STRING
    "methods whose Tiny models the pig tool compiles")
# The Paper preset (algo.md §8) is opt-in per method: each adds a translation unit
# of minutes to the tool's build, which the README's command 1 does not need.
set(PIG_CLI_PAPER_METHODS "" CACHE STRING
    "methods whose Paper-preset (pixels) models the pig tool compiles, e.g. pigdreamer;safedreamer")
# PIG_CLI_UNITY compiles the tool's method units as one unity unit (tools/test.sh,
# whose tool carries Tiny models only). Off by default: with the Small models of every
# method that one unit would hold the whole tool's compile, which separate units
# spread over the cores.
option(PIG_CLI_UNITY "compile the pig tool's method units as one unity translation unit" OFF)

# Dependencies come from Debian packages only. Eigen's version file is SameMajorVersion,
# so ask for no version and check the floor ourselves (style.md §0).
find_package(Eigen3 REQUIRED NO_MODULE)
if(Eigen3_VERSION VERSION_LESS 3.4)
  message(FATAL_ERROR "pig needs Eigen >= 3.4, found ${Eigen3_VERSION}")
endif()
find_package(box2d 2.4 QUIET)
find_package(PNG QUIET)

# pig::pig: the models, training and deployment. Needs Eigen only.
add_library(pig INTERFACE)
add_library(pig::pig ALIAS pig)
target_include_directories(pig INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(pig INTERFACE cxx_std_17)
target_link_libraries(pig INTERFACE Eigen3::Eigen)

# pig::compiled: pig::pig with the hand-written kernels compiled once into a
# static library instead of in every translation unit that multiplies
# (kernels/linkage.hpp; fmt and spdlog offer the same choice). Same code, same
# floats; our own tests, benches, tools and examples link it. -O3 without
# -march: the kernels pick their instruction set at run time (target
# attributes), so the library runs on any x86-64 CPU.
add_library(pig_compiled STATIC src/pig_compiled.cpp)
add_library(pig::compiled ALIAS pig_compiled)
set_target_properties(pig_compiled PROPERTIES EXPORT_NAME compiled POSITION_INDEPENDENT_CODE ON)
target_link_libraries(pig_compiled PUBLIC pig)
target_compile_definitions(pig_compiled PUBLIC PIG_COMPILED=1)
target_compile_options(pig_compiled PRIVATE -O3 -Wall -Wextra)
if(PIG_SANITIZE)
  target_compile_options(pig_compiled PRIVATE -O1 -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
endif()

# pig::env: the Box2D safety-navigation suite (and PNG output of its views).
set(PIG_HAVE_ENV OFF)
if(box2d_FOUND AND PNG_FOUND)
  set(PIG_HAVE_ENV ON)
  add_library(pig_env INTERFACE)
  add_library(pig::env ALIAS pig_env)
  set_target_properties(pig_env PROPERTIES EXPORT_NAME env)
  target_link_libraries(pig_env INTERFACE pig box2d::box2d PNG::PNG)
else()
  message(STATUS "pig: Box2D 2.4 or libpng not found; pig::env, the tools and env tests are skipped")
endif()

# Flags for our own binaries only; the INTERFACE targets impose nothing on users.
# Never -ffast-math: NaN checks and losses rely on IEEE semantics.
# Both carry C++17 for the units that do not link pig::pig (test main, alloc counter):
# clang 14 defaults to C++14.
add_library(pig_warnings INTERFACE)
target_compile_options(pig_warnings INTERFACE -Wall -Wextra)
target_compile_features(pig_warnings INTERFACE cxx_std_17)
add_library(pig_fast INTERFACE)
target_compile_options(pig_fast INTERFACE -Wall -Wextra)
target_compile_features(pig_fast INTERFACE cxx_std_17)
if(PIG_NATIVE)
  # GCC 12 reports false '(maybe-)uninitialized' ('__Y' in avx512fintrin.h) and
  # 'aggressive-loop-optimizations' warnings from inside its own AVX-512
  # intrinsics headers when Eigen kernels are inlined at -march=native. They are
  # not in our code, so silence exactly those here (after -Wall, which would turn
  # them back on); the tests build without -march=native and keep them on.
  target_compile_options(pig_fast INTERFACE -O3 -march=native
    $<$<CXX_COMPILER_ID:GNU>:-Wno-uninitialized -Wno-maybe-uninitialized -Wno-aggressive-loop-optimizations>)
endif()

if(PIG_BUILD_TESTS OR PIG_BUILD_BENCH)
  # Counts operator new and malloc, for the zero-allocation tests and the benches' allocs counters.
  add_library(pig_alloc_counter OBJECT tests/support/alloc_counter.cpp)
  target_include_directories(pig_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(pig_alloc_counter PUBLIC pig_warnings)
  if(PIG_SANITIZE)
    target_compile_definitions(pig_alloc_counter PUBLIC PIG_SANITIZED=1)
    target_compile_options(pig_alloc_counter PRIVATE -fsanitize=address,undefined)
  endif()
endif()

if(PIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PIG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PIG_BUILD_TOOLS AND PIG_HAVE_ENV)
  add_subdirectory(tools)
endif()
if(PIG_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# Install and export: find_package(pig) gives pig::pig, and pig::env when Box2D is present.
install(DIRECTORY include/pig DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS pig pig_compiled EXPORT pigTargets)
install(EXPORT pigTargets NAMESPACE pig:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/pig)
if(PIG_HAVE_ENV)
  install(TARGETS pig_env EXPORT pigEnvTargets)
  install(EXPORT pigEnvTargets NAMESPACE pig:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/pig)
endif()
configure_package_config_file(cmake/pigConfig.cmake.in ${PROJECT_BINARY_DIR}/pigConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/pig)
# 0.x: minor versions may break the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pigConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/pigConfig.cmake ${PROJECT_BINARY_DIR}/pigConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/pig)
