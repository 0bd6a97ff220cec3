# The pig command-line tool: one binary with subcommands (train, eval, render, plot, export).
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(tool_srcs)
  add_executable(pig_cli ${tool_srcs})
  set_target_properties(pig_cli PROPERTIES OUTPUT_NAME pig)
  target_include_directories(pig_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(pig_cli PRIVATE pig::env pig::compiled pig_fast)
  # The CLI smoke tests run only Tiny models of some methods: tools/test.sh sets
  # PIG_CLI_TINY_ONLY and PIG_CLI_TINY_METHODS to cut the tool's compile time (each
  # method's models are one translation unit of minutes); the default build
  # carries the Small preset of every method and the Tiny one of some, and the
  # Paper preset only of the methods in PIG_CLI_PAPER_METHODS.
  if(PIG_CLI_TINY_ONLY)
    target_compile_definitions(pig_cli PRIVATE PIG_CLI_TINY_ONLY=1)
  endif()
  # PIG_CLI_WITH_TINY_<NAME> / PIG_CLI_WITH_PAPER_<NAME> (tools/methods.hpp): per
  # method unit, so that opting one method into the Paper preset recompiles that unit
  # only. PIG_CLI_UNITY (tools/test.sh) compiles the method units as one unity unit
  # instead: they share the trainer, the env and the world models, and a unity build
  # takes no per-file definitions, so there they are defined for the whole tool.
  set(method_srcs)
  foreach(src ${tool_srcs})
    get_filename_component(name ${src} NAME_WE)
    if(name MATCHES "^method_(.+)$")
      set(method ${CMAKE_MATCH_1})
      string(TOUPPER ${method} upper)
      set(with_small 0)
      set(with_tiny 0)
      set(with_paper 0)
      if(NOT PIG_CLI_TINY_ONLY AND ("all" IN_LIST PIG_CLI_SMALL_METHODS OR method IN_LIST PIG_CLI_SMALL_METHODS))
        set(with_small 1)
      endif()
      if(method IN_LIST PIG_CLI_TINY_METHODS)
        set(with_tiny 1)
      endif()
      if(method IN_LIST PIG_CLI_PAPER_METHODS)
        set(with_paper 1)
      endif()
      set(defs PIG_CLI_WITH_SMALL_${upper}=${with_small} PIG_CLI_WITH_TINY_${upper}=${with_tiny}
               PIG_CLI_WITH_PAPER_${upper}=${with_paper})
      if(PIG_CLI_UNITY)
        target_compile_definitions(pig_cli PRIVATE ${defs})
      else()
        set_source_files_properties(${src} PROPERTIES COMPILE_DEFINITIONS "${defs}")
      endif()
      list(APPEND method_srcs ${src})
    endif()
  endforeach()
  if(PIG_CLI_UNITY)
    set_target_properties(pig_cli PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
    set_source_files_properties(${method_srcs} PROPERTIES UNITY_GROUP methods)
  endif()
  install(TARGETS pig_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
# pig plot finds tools/plot.py in the source tree it was built from (or beside the binary).
if(TARGET pig_cli)
  target_compile_definitions(pig_cli PRIVATE PIG_TOOLS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  install(PROGRAMS ${CMAKE_CURRENT_SOURCE_DIR}/plot.py DESTINATION ${CMAKE_INSTALL_DATADIR}/pig)
  install(PROGRAMS ${CMAKE_CURRENT_SOURCE_DIR}/report.py DESTINATION ${CMAKE_INSTALL_DATADIR}/pig)
endif()
