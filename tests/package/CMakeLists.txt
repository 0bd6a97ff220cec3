# A consumer of the installed package: proves find_package(pig), pig::pig and pig::compiled work.
cmake_minimum_required(VERSION 3.22)
project(pig_consumer LANGUAGES CXX)
find_package(pig 0.1 REQUIRED)
add_executable(pig_consumer main.cpp)
target_link_libraries(pig_consumer PRIVATE pig::pig)
# The compiled mode: pig::pig with the kernels from the installed static library.
add_executable(pig_consumer_compiled main_compiled.cpp)
target_link_libraries(pig_consumer_compiled PRIVATE pig::compiled)
if(TARGET pig::env)
  add_executable(pig_consumer_env main_env.cpp)
  target_link_libraries(pig_consumer_env PRIVATE pig::env)
endif()
