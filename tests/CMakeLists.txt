# One test binary per area (tests/<area>/*.cpp): link time, not compile time, dominates
# on 2 cores, and doctest_discover_tests still puts every TEST_CASE into ctest.
find_package(doctest 2.4 REQUIRED)
include(doctest)

add_library(pig_test_main OBJECT support/main.cpp)
target_link_libraries(pig_test_main PUBLIC doctest::doctest pig_warnings)

set(PIG_SAN_FLAGS)
if(PIG_SANITIZE)
  set(PIG_SAN_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_compile_options(pig_test_main PUBLIC ${PIG_SAN_FLAGS})
endif()

function(pig_test_area area)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  set(exe test_${area})
  add_executable(${exe} ${srcs} $<TARGET_OBJECTS:pig_test_main> $<TARGET_OBJECTS:pig_alloc_counter>)
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_link_libraries(${exe} PRIVATE doctest::doctest pig_warnings ${ARGN})
  # -O2 keeps double-precision gradient checks quick; -ffp-contract=off keeps results
  # independent of FMA contraction decisions (Box2D does the same for determinism).
  target_compile_options(${exe} PRIVATE -O2 -ffp-contract=off ${PIG_SAN_FLAGS})
  target_link_options(${exe} PRIVATE ${PIG_SAN_FLAGS})
  target_compile_definitions(${exe} PRIVATE PIG_TEST_DATA_DIR="${CMAKE_CURRENT_BINARY_DIR}/data_${area}")
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/data_${area})
  doctest_discover_tests(${exe} TEST_PREFIX "${area}: " ADD_LABELS 1)
endfunction()

pig_test_area(core pig::pig)
pig_test_area(nn pig::pig)
pig_test_area(conv pig::pig)
pig_test_area(dist pig::pig)
pig_test_area(model pig::pig)
pig_test_area(agent pig::pig)
pig_test_area(train pig::pig)
if(PIG_HAVE_ENV)
  pig_test_area(env pig::env)
  pig_test_area(camera pig::env)
endif()

# Compile-fail tests: each tests/compile_fail/NAME.cpp starts with "// expect: REGEX".
# The test passes only when compiling it fails with a diagnostic matching REGEX, so an
# unrelated error (a typo, a missing header) does not count as a pass.
file(GLOB cf_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/*.cpp)
foreach(src ${cf_srcs})
  get_filename_component(name ${src} NAME_WE)
  file(STRINGS ${src} expect_line LIMIT_COUNT 1 REGEX "^// expect: ")
  string(REGEX REPLACE "^// expect: " "" expect "${expect_line}")
  add_executable(compile_fail_${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(compile_fail_${name} PRIVATE pig::pig)
  add_test(NAME "compile_fail: ${name}"
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_fail_${name})
  set_tests_properties("compile_fail: ${name}" PROPERTIES PASS_REGULAR_EXPRESSION "${expect}")
endforeach()

# The package test: install this build, then configure and build a consumer against
# the install tree with find_package(pig), and run it.
if(NOT PIG_SANITIZE)
  set(pkg_prefix ${CMAKE_BINARY_DIR}/_install)
  add_test(NAME "package: install" COMMAND ${CMAKE_COMMAND} --install ${CMAKE_BINARY_DIR} --prefix ${pkg_prefix})
  set_tests_properties("package: install" PROPERTIES FIXTURES_SETUP pig_installed)
  add_test(NAME "package: consumer"
           COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${CMAKE_CURRENT_SOURCE_DIR}/package
                   ${CMAKE_BINARY_DIR}/_consumer --build-generator ${CMAKE_GENERATOR}
                   --build-options -DCMAKE_PREFIX_PATH=${pkg_prefix} -DCMAKE_BUILD_TYPE=Release
                   --test-command pig_consumer)
  set_tests_properties("package: consumer" PROPERTIES FIXTURES_REQUIRED pig_installed
                       PASS_REGULAR_EXPRESSION "pig consumer ok")
endif()

# The trainer tests drive real tasks of the env suite.
if(PIG_HAVE_ENV AND TARGET test_train)
  target_link_libraries(test_train PRIVATE pig::env)
endif()
