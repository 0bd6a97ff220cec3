# The pig command-line tool: one binary with subcommands (train, eval, render, plot, export).
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(tool_srcs)
  add_executable(pig_cli ${tool_srcs})
  set_target_properties(pig_cli PROPERTIES OUTPUT_NAME pig)
  target_include_directories(pig_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(pig_cli PRIVATE pig::env pig_fast)
  # The CLI smoke tests run only Tiny models: tools/test.sh turns this on to halve
  # the tool's compile time; the default build carries every preset.
  option(PIG_CLI_TINY_ONLY "compile only the Tiny-preset models into the pig tool" OFF)
  if(PIG_CLI_TINY_ONLY)
    target_compile_definitions(pig_cli PRIVATE PIG_CLI_TINY_ONLY=1)
  endif()
  install(TARGETS pig_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
# pig plot finds tools/plot.py in the source tree it was built from (or beside the binary).
if(TARGET pig_cli)
  target_compile_definitions(pig_cli PRIVATE PIG_TOOLS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  install(PROGRAMS ${CMAKE_CURRENT_SOURCE_DIR}/plot.py DESTINATION ${CMAKE_INSTALL_DATADIR}/pig)
endif()
