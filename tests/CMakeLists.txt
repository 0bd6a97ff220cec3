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

# Which areas this build compiles: tests/<area>/, and compile_fail and package (the
# tests below). tools/test.sh splits them over three trees (see there).
set(PIG_TEST_AREAS "core;kernels;nn;conv;compose;dist;model;agent;train;pig;env;camera;compile_fail;package" CACHE STRING
    "test areas to build")

# PIG_TEST_UNITY_AREAS: the areas compiled as one unity translation unit each
# (tools/test.sh sets it). It pays where an area's files instantiate the same models
# or env code. Measured with clang -O1, one core, the files as separate units against
# one unity unit: pig 640 s against 277 s, model 370 s against 221 s, and under ASan
# env 153 s against 41-47 s, camera 51 s against 46 s. It does not pay where each file
# instantiates its own layer sizes: under ASan nn 295 s against 268 s, dist 75 s
# against 94 s, and compose 223 s against 198 s is too little for one long unit.
# Every test file puts its code, after its #includes, in a namespace named after the
# file: a unity unit would merge the files' anonymous namespaces. Empty by default, so
# that a developer's edit of one test file recompiles that file only.
set(PIG_TEST_UNITY_AREAS "" CACHE STRING "test areas compiled as one unity translation unit each")
option(PIG_TEST_SHIPPED_FLAGS "build the tests with the flags of our shipped binaries (-O3 -march=native) instead of -O1" OFF)
if(PIG_TEST_SHIPPED_FLAGS AND PIG_SANITIZE)
  message(FATAL_ERROR "PIG_TEST_SHIPPED_FLAGS and PIG_SANITIZE exclude each other: the sanitizer tree builds at -O1")
endif()

function(pig_test_area area)
  if(NOT area IN_LIST PIG_TEST_AREAS)
    return()
  endif()
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  set(exe test_${area})
  add_executable(${exe} ${srcs} $<TARGET_OBJECTS:pig_test_main> $<TARGET_OBJECTS:pig_alloc_counter>)
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_link_libraries(${exe} PRIVATE doctest::doctest pig_warnings ${ARGN})
  # -O1: the tests' run time is seconds either way, their compile time (template
  # instantiation on 2 cores) is not, and -O1 compiles about a third faster than -O2;
  # it is also the usual ASan level. -ffp-contract=off keeps results independent of
  # FMA contraction decisions (Box2D does the same for determinism).
  # PIG_TEST_SHIPPED_FLAGS instead builds them as our binaries ship (pig_fast:
  # -O3 -march=native under PIG_NATIVE, the compiler's own FP contraction), so that
  # the bit-equality and determinism tests check the configuration users run.
  if(PIG_TEST_SHIPPED_FLAGS)
    target_link_libraries(${exe} PRIVATE pig_fast)
  else()
    target_compile_options(${exe} PRIVATE -O1 -ffp-contract=off ${PIG_SAN_FLAGS})
  endif()
  target_link_options(${exe} PRIVATE ${PIG_SAN_FLAGS})
  target_compile_definitions(${exe} PRIVATE PIG_TEST_DATA_DIR="${CMAKE_CURRENT_BINARY_DIR}/data_${area}")
  if(area IN_LIST PIG_TEST_UNITY_AREAS)
    set_target_properties(${exe} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  endif()
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/data_${area})
  # "<area>/<test case>": cmake -D, through which the prefix reaches the discovery
  # script, drops a trailing space, so "area: " came out as "area:" glued to the name.
  doctest_discover_tests(${exe} TEST_PREFIX "${area}/" ADD_LABELS 1)
endfunction()

pig_test_area(core pig::compiled)
pig_test_area(kernels pig::compiled)
pig_test_area(nn pig::compiled)
pig_test_area(conv pig::compiled)
pig_test_area(compose pig::compiled)
pig_test_area(dist pig::compiled)
pig_test_area(model pig::compiled)
pig_test_area(agent pig::compiled)
pig_test_area(train pig::compiled)
pig_test_area(pig pig::compiled)
if(PIG_HAVE_ENV)
  pig_test_area(env pig::env pig::compiled)
  pig_test_area(camera pig::env pig::compiled)
endif()

# Compile-fail tests: each tests/compile_fail/NAME.cpp starts with "// expect: REGEX".
# The test passes only when compiling it fails with a diagnostic matching REGEX, so an
# unrelated error (a typo, a missing header) does not count as a pass.
file(GLOB cf_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/*.cpp)
if(PIG_SANITIZE OR NOT "compile_fail" IN_LIST PIG_TEST_AREAS)
  set(cf_srcs)
endif()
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
if(NOT PIG_SANITIZE AND "package" IN_LIST PIG_TEST_AREAS)
  set(pkg_prefix ${CMAKE_BINARY_DIR}/_install)
  add_test(NAME "package: install" COMMAND ${CMAKE_COMMAND} --install ${CMAKE_BINARY_DIR} --prefix ${pkg_prefix})
  set_tests_properties("package: install" PROPERTIES FIXTURES_SETUP pig_installed)
  add_test(NAME "package: consumer"
           COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${CMAKE_CURRENT_SOURCE_DIR}/package
                   ${CMAKE_BINARY_DIR}/_consumer --build-generator ${CMAKE_GENERATOR}
                   --build-options -DCMAKE_PREFIX_PATH=${pkg_prefix} -DCMAKE_BUILD_TYPE=Release
                   --test-command pig_consumer)
  set_tests_properties("package: consumer" PROPERTIES FIXTURES_REQUIRED pig_installed FIXTURES_SETUP pig_consumer_built
                       PASS_REGULAR_EXPRESSION "pig consumer ok")
  add_test(NAME "package: compiled consumer" COMMAND ${CMAKE_BINARY_DIR}/_consumer/pig_consumer_compiled)
  set_tests_properties("package: compiled consumer" PROPERTIES FIXTURES_REQUIRED pig_consumer_built
                       PASS_REGULAR_EXPRESSION "pig compiled consumer ok")
endif()

# The trainer tests drive real tasks of the env suite.
if(PIG_HAVE_ENV AND TARGET test_train)
  target_link_libraries(test_train PRIVATE pig::env)
endif()

# Smoke tests of the pig CLI (tools/*.cpp): a tiny SafeDreamer lidar run with its
# evaluation and plot; a tiny PIGDreamer pixel run, its export and the exported
# controller driving the environment (examples/env_controller_closed_loop); and
# the usage errors (exit code 2) and refusals (exit code 1) a user hits first.
if(PIG_HAVE_ENV AND PIG_BUILD_TOOLS AND NOT PIG_SANITIZE)
  set(cli_run ${CMAKE_CURRENT_BINARY_DIR}/data_cli/run)
  set(cli_pig_run ${CMAKE_CURRENT_BINARY_DIR}/data_cli/pig)
  set(cli_pig $<TARGET_FILE:pig_cli>)
  add_test(NAME "cli: clean" COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/data_cli)
  set_tests_properties("cli: clean" PROPERTIES FIXTURES_SETUP pig_cli_clean)
  add_test(NAME "cli: train tiny lidar"
           COMMAND ${cli_pig} train --method safedreamer --preset tiny --obs lidar --steps 1200 --train-ratio 10
                   --eval-every 600 --eval-episodes 1 --log-every 200 --seed 1 --quiet --out ${cli_run})
  set_tests_properties("cli: train tiny lidar" PROPERTIES FIXTURES_REQUIRED pig_cli_clean FIXTURES_SETUP pig_cli_run
                       PASS_REGULAR_EXPRESSION "finished at 1200/1200")
  # Under ctest stderr is a pipe: the progress comes as whole lines (no carriage returns),
  # the last one at the end of the run.
  add_test(NAME "cli: progress into a pipe is whole lines"
           COMMAND ${cli_pig} train --method safedreamer --preset tiny --obs lidar --steps 1100 --train-ratio 10
                   --eval-every 0 --log-every 500 --seed 2 --out ${CMAKE_CURRENT_BINARY_DIR}/data_cli/progress)
  set_tests_properties("cli: progress into a pipe is whole lines" PROPERTIES FIXTURES_REQUIRED pig_cli_clean
                       FIXTURES_SETUP pig_cli_progress PASS_REGULAR_EXPRESSION "\n  1100/1100 env steps 100.0%[^\n]* updates [^\n]*lambda [^\n]*\n"
                       FAIL_REGULAR_EXPRESSION "\r")
  # Resuming the finished run appends a second segments.jsonl line; each names the
  # binary by the digest sha256sum prints for it.
  add_test(NAME "cli: segments.jsonl lists each process on a run with its binary's SHA-256"
           COMMAND sh -c "\"$0\" train --method safedreamer --preset tiny --obs lidar --steps 1100 --train-ratio 10 --eval-every 0 --log-every 500 --seed 2 --quiet --out \"$1\" --resume && /usr/bin/python3 -c 'import hashlib, json, sys; seg = [json.loads(l) for l in open(sys.argv[1] + \"/segments.jsonl\")]; sha = hashlib.sha256(open(sys.argv[2], \"rb\").read()).hexdigest(); print(seg); sys.exit(0 if [(s[\"from_step\"], s[\"resumed\"]) for s in seg] == [(0, False), (1100, True)] and all(s[\"binary_sha256\"] == sha for s in seg) else 1)' \"$1\" \"$0\""
                   ${cli_pig} ${CMAKE_CURRENT_BINARY_DIR}/data_cli/progress)
  set_tests_properties("cli: segments.jsonl lists each process on a run with its binary's SHA-256" PROPERTIES
                       FIXTURES_REQUIRED pig_cli_progress)
  # pig status reads the run back: its last evaluation as metrics.jsonl holds it (to
  # the 4 digits printed), the finished budget and the one process of segments.jsonl.
  add_test(NAME "cli: status reports a run as its files hold it"
           COMMAND sh -c "\"$0\" status \"$1\" > \"$1\"/status.txt && cat \"$1\"/status.txt && /usr/bin/python3 -c 'import json, re, sys; d = sys.argv[1]; out = open(d + \"/status.txt\").read(); ev = [json.loads(l) for l in open(d + \"/metrics.jsonl\") if json.loads(l)[\"kind\"] == \"eval\"][-1]; m = re.search(r\"last eval   at (\\d+) env steps: return (\\S+) \\+- (\\S+), cost (\\S+) \\+- (\\S+) \\(episodes: (\\d+)\\)\", out); got = [float(x) for x in m.groups()]; want = [ev[k] for k in (\"env_steps\", \"return_mean\", \"return_std\", \"cost_mean\", \"cost_std\", \"episodes\")]; ok = all(abs(g - w) <= 1e-3 * max(1.0, abs(w)) for g, w in zip(got, want)) and \"1200 / 1200 env steps (100.0%), finished\" in out and re.search(r\"processes   1 \\(segments.jsonl\\); from 0: [0-9a-f]{12}\", out); sys.exit(0 if ok else 1)' \"$1\""
                   ${cli_pig} ${cli_run})
  set_tests_properties("cli: status reports a run as its files hold it" PROPERTIES FIXTURES_REQUIRED pig_cli_run)
  add_test(NAME "cli: eval" COMMAND ${cli_pig} eval --run ${cli_run} --episodes 2 --seed 3)
  set_tests_properties("cli: eval" PROPERTIES FIXTURES_REQUIRED pig_cli_run PASS_REGULAR_EXPRESSION "return .* \\+- ")
  # pig eval names the policy that acted (the run's --eval-policy) and prints each episode.
  add_test(NAME "cli: eval prints its policy and each episode"
           COMMAND ${cli_pig} eval --run ${cli_run} --episodes 2 --seed 3)
  set_tests_properties("cli: eval prints its policy and each episode" PROPERTIES FIXTURES_REQUIRED pig_cli_run
                       PASS_REGULAR_EXPRESSION "policy sample.*episode 1: return [-0-9.]+, cost [0-9.]+\n  episode 2: return")
  # The train lines carry the estimate the cost limit bounds (j_c) beside the last
  # training episode's real cost and the estimator applied to that episode's costs
  # (the tiny run's first episode ends at 1000 env steps; its last line is at 1200).
  add_test(NAME "cli: train lines log j_c beside the last episode's cost"
           COMMAND sh -c "grep '\"kind\": \"train\"' \"$0\" | tail -1 | grep '\"j_c\": [-0-9]' | grep '\"last_episode_cost\": [0-9]' | grep -q '\"last_episode_j_c\": [0-9]'"
                   ${cli_run}/metrics.jsonl)
  set_tests_properties("cli: train lines log j_c beside the last episode's cost" PROPERTIES
                       FIXTURES_REQUIRED pig_cli_run)
  add_test(NAME "cli: plot" COMMAND ${cli_pig} plot ${cli_run} --out ${cli_run}/curves.png --cost-limit 2)
  set_tests_properties("cli: plot" PROPERTIES FIXTURES_REQUIRED pig_cli_run PASS_REGULAR_EXPRESSION "wrote .*curves.png")
  # --multiplier adds a third panel from the train lines: the PNG read back (IHDR
  # width, bytes 16-19) is half as wide again as the two-panel plot of the same run.
  add_test(NAME "cli: plot --multiplier adds the multiplier panel"
           COMMAND sh -c "\"$0\" plot \"$1\" --out \"$1\"/two.png && \"$0\" plot \"$1\" --multiplier --out \"$1\"/three.png && /usr/bin/python3 -c 'import sys; w = [int.from_bytes(open(f, \"rb\").read(24)[16:20], \"big\") for f in sys.argv[1:]]; print(\"widths\", w); sys.exit(0 if w[1] > 1.4 * w[0] else 1)' \"$1\"/two.png \"$1\"/three.png"
                   ${cli_pig} ${cli_run})
  set_tests_properties("cli: plot --multiplier adds the multiplier panel" PROPERTIES FIXTURES_REQUIRED pig_cli_run)
  # --constraint adds a panel of j_c, last_episode_j_c and last_episode_cost: one panel more.
  add_test(NAME "cli: plot --constraint adds the constraint panel"
           COMMAND sh -c "\"$0\" plot \"$1\" --out \"$1\"/c2.png && \"$0\" plot \"$1\" --constraint --cost-limit 2 --out \"$1\"/c3.png && /usr/bin/python3 -c 'import sys; w = [int.from_bytes(open(f, \"rb\").read(24)[16:20], \"big\") for f in sys.argv[1:]]; print(\"widths\", w); sys.exit(0 if w[1] > 1.4 * w[0] else 1)' \"$1\"/c2.png \"$1\"/c3.png"
                   ${cli_pig} ${cli_run})
  set_tests_properties("cli: plot --constraint adds the constraint panel" PROPERTIES FIXTURES_REQUIRED pig_cli_run)
  # PIG -Unprivileged is SafeDreamer under its own label: the same flags give the same
  # metrics as the SafeDreamer run above (wall-clock rates aside), and config.json
  # differs only in "method".
  add_test(NAME "cli: pig_unprivileged trains as safedreamer under its own label"
           COMMAND sh -c "\"$0\" train --method pig_unprivileged --preset tiny --obs lidar --steps 1200 --train-ratio 10 --eval-every 600 --eval-episodes 1 --log-every 200 --seed 1 --quiet --out \"$2\" && /usr/bin/python3 -c 'import json, sys; a, b = sys.argv[1:]; rd = lambda d: [{k: v for k, v in json.loads(l).items() if not k.endswith(\"_per_s\")} for l in open(d + \"/metrics.jsonl\")]; ca, cb = json.load(open(a + \"/config.json\")), json.load(open(b + \"/config.json\")); ok = rd(a) == rd(b) and len(rd(a)) > 0 and ca[\"method\"] == \"safedreamer\" and cb[\"method\"] == \"pig_unprivileged\" and {k: v for k, v in ca.items() if k != \"method\"} == {k: v for k, v in cb.items() if k != \"method\"}; print(\"same metrics\" if ok else \"differ\"); sys.exit(0 if ok else 1)' \"$1\" \"$2\""
                   ${cli_pig} ${cli_run} ${CMAKE_CURRENT_BINARY_DIR}/data_cli/unprivileged)
  set_tests_properties("cli: pig_unprivileged trains as safedreamer under its own label" PROPERTIES
                       FIXTURES_REQUIRED pig_cli_run)
  # --until cuts every run at one budget and --table writes the plotted numbers: the
  # tiny run evaluates at 600 and 1200 env steps, so --until 600 leaves one column, and
  # the run given twice under one label spreads by 0 (tests/support/check_plot_table.py
  # reads metrics.jsonl on its own).
  set(check_table ${CMAKE_CURRENT_SOURCE_DIR}/support/check_plot_table.py)
  add_test(NAME "cli: plot --until and --table write the numbers of the runs up to one budget"
           COMMAND sh -c "\"$0\" plot \"$1\" --multiplier --until 600 --table \"$1\"/until.md --out \"$1\"/until.png && /usr/bin/python3 \"$2\" \"$1\"/until.md \"$1\" 600 1 --multiplier && \"$0\" plot \"$1\" \"$1\" --label twice --label twice --table \"$1\"/twice.md --out \"$1\"/twice.png && /usr/bin/python3 \"$2\" \"$1\"/twice.md \"$1\" 1e9 2"
                   ${cli_pig} ${cli_run} ${check_table})
  set_tests_properties("cli: plot --until and --table write the numbers of the runs up to one budget" PROPERTIES
                       FIXTURES_REQUIRED pig_cli_run)

  # Every registered task trains a few updates on the one model per (method, preset,
  # obs), its vectors zero-padded into the record (train/trainer.hpp); the names come
  # from the list a mistyped --task prints.
  add_test(NAME "cli: every registered task trains a few updates"
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/train/cli_every_task.py ${cli_pig}
                   ${CMAKE_CURRENT_BINARY_DIR}/data_cli/tasks)
  set_tests_properties("cli: every registered task trains a few updates" PROPERTIES FIXTURES_REQUIRED pig_cli_clean
                       PASS_REGULAR_EXPRESSION "tasks trained")
  # The paper's Lagrangian constants by name (its hyper-parameter table): config.json
  # records lambda_0 = 0.01 and mu_0 = 1e-6.
  add_test(NAME "cli: --lagrange-init paper and --penalty-init paper record the paper's constants"
           COMMAND sh -c "\"$0\" train --method safedreamer --preset tiny --obs lidar --steps 60 --train-ratio 10 --eval-every 0 --lagrange-init paper --penalty-init paper --quiet --out \"$1\" && /usr/bin/python3 -c 'import json, sys; c = json.load(open(sys.argv[1] + \"/config.json\")); print(c[\"lagrange_init\"], c[\"penalty_init\"]); sys.exit(0 if (c[\"lagrange_init\"], c[\"penalty_init\"]) == (0.01, 1e-6) else 1)' \"$1\""
                   ${cli_pig} ${CMAKE_CURRENT_BINARY_DIR}/data_cli/paper_constants)
  set_tests_properties("cli: --lagrange-init paper and --penalty-init paper record the paper's constants" PROPERTIES
                       FIXTURES_REQUIRED pig_cli_clean)

  add_test(NAME "cli: train pigdreamer tiny pixels"
           COMMAND ${cli_pig} train --method pigdreamer --preset tiny --obs pixels --steps 1200 --train-ratio 10
                   --eval-every 600 --eval-episodes 1 --log-every 200 --seed 1 --quiet --out ${cli_pig_run})
  set_tests_properties("cli: train pigdreamer tiny pixels" PROPERTIES FIXTURES_REQUIRED pig_cli_clean
                       FIXTURES_SETUP pig_cli_pig_run PASS_REGULAR_EXPRESSION "finished at 1200/1200")
  add_test(NAME "cli: pigdreamer logs its align and privileged terms"
           COMMAND sh -c "grep '\"kind\": \"train\"' \"$0\" | tail -1 | grep '\"align\": [0-9]' | grep '\"priv_kl\": [0-9]' | grep -q '\"naive_priv_decoder\": [0-9]'"
                   ${cli_pig_run}/metrics.jsonl)
  set_tests_properties("cli: pigdreamer logs its align and privileged terms" PROPERTIES FIXTURES_REQUIRED pig_cli_pig_run)
  # Scaffolder and Distill: at action repeat 1, 1200 env steps span the end of the
  # first 1000-step episode (the exploration actor's / teacher's, after the prefill)
  # and the start of the second (the deployed actor's); the extra terms are logged.
  foreach(m scaffolder distill)
    if(NOT m IN_LIST PIG_CLI_TINY_METHODS)
      continue()
    endif()
    add_test(NAME "cli: train ${m} tiny pixels"
             COMMAND ${cli_pig} train --method ${m} --preset tiny --obs pixels --steps 1200 --action-repeat 1
                     --train-ratio 2 --eval-every 1200 --eval-episodes 1 --log-every 400 --seed 1 --quiet
                     --out ${CMAKE_CURRENT_BINARY_DIR}/data_cli/${m})
    set_tests_properties("cli: train ${m} tiny pixels" PROPERTIES FIXTURES_REQUIRED pig_cli_clean
                         FIXTURES_SETUP pig_cli_${m} PASS_REGULAR_EXPRESSION "finished at 1200/1200")
    add_test(NAME "cli: ${m} logs its privileged-model and exploration terms"
             COMMAND sh -c "grep '\"kind\": \"train\"' \"$0\" | tail -1 | grep '\"priv_decoder\": [0-9]' | grep -q '\"explore_entropy\": [-0-9]'"
                     ${CMAKE_CURRENT_BINARY_DIR}/data_cli/${m}/metrics.jsonl)
    set_tests_properties("cli: ${m} logs its privileged-model and exploration terms" PROPERTIES
                         FIXTURES_REQUIRED pig_cli_${m})
  endforeach()
  add_test(NAME "cli: export" COMMAND ${cli_pig} export --run ${cli_pig_run} --out ${cli_pig_run}/policy.bin)
  set_tests_properties("cli: export" PROPERTIES FIXTURES_REQUIRED pig_cli_pig_run FIXTURES_SETUP pig_cli_policy
                       PASS_REGULAR_EXPRESSION "encoder, naive RSSM, actor")
  if(PIG_BUILD_EXAMPLES)
    add_test(NAME "cli: exported controller drives the environment"
             COMMAND $<TARGET_FILE:example_env_controller_closed_loop> ${cli_pig_run}/policy.bin SafetyPointGoal1 1 tiny)
    set_tests_properties("cli: exported controller drives the environment" PROPERTIES FIXTURES_REQUIRED pig_cli_policy
                         PASS_REGULAR_EXPRESSION "latency over 250 steps .* p50 [0-9.]+ +p90")
    add_test(NAME "cli: controller refuses a file of another preset"
             COMMAND $<TARGET_FILE:example_env_controller_closed_loop> ${cli_pig_run}/policy.bin SafetyPointGoal1 1 small)
    set_tests_properties("cli: controller refuses a file of another preset" PROPERTIES FIXTURES_REQUIRED pig_cli_policy
                         WILL_FAIL TRUE)
  endif()

  # Exit code and message: a wrapper shell checks both.
  function(pig_cli_expect name code regex)
    add_test(NAME "cli: ${name}"
             COMMAND sh -c "out=$(\"$0\" \"$@\" 2>&1); rc=$?; echo \"$out\"; test $rc -eq ${code} && echo \"$out\" | grep -q -E -e '${regex}'"
                     ${cli_pig} ${ARGN})
    set_tests_properties("cli: ${name}" PROPERTIES FIXTURES_REQUIRED pig_cli_run)
  endfunction()
  pig_cli_expect("bad flag exits 2" 2 "unknown flag --bogus" train --bogus 1 --out ${cli_run}_x)
  pig_cli_expect("status without a run directory exits 2" 2 "no run directory given" status)
  pig_cli_expect("status of a directory holding no run exits 1" 1 "has no config.json" status ${cli_run}_x)
  pig_cli_expect("bad number exits 2" 2 "needs an integer" train --steps ten --out ${cli_run}_x)
  pig_cli_expect("unknown method exits 2" 2 "unknown method .bogus" train --method bogus --out ${cli_run}_x)
  pig_cli_expect("method not compiled for preset exits 2" 2 "not compiled" train --method pig_norep --preset tiny
                 --out ${cli_run}_x)
  # The help's "compiled" lines come from the method units: this build (tools/test.sh)
  # carries only Tiny models, the default build also the Small ones.
  pig_cli_expect("train --help lists what this binary carries" 0
                 "^ +safedreamer: (small pixels, small lidar, )?tiny lidar$" train --help)
  pig_cli_expect("unknown task exits 2" 2 "unknown task" train --task SafetyPointGoal9 --out ${cli_run}_x)
  pig_cli_expect("paper preset not compiled exits 2" 2 "not compiled .*-DPIG_CLI_PAPER_METHODS=pigdreamer" train
                 --preset paper --out ${cli_run}_x)
  pig_cli_expect("paper preset on lidar exits 2" 2 "for pixels only" train --method safedreamer --preset paper --obs lidar
                 --out ${cli_run}_x)
  pig_cli_expect("unknown preset exits 2" 2 "--preset must be small, tiny or paper, got .huge" train --preset huge
                 --out ${cli_run}_x)
  pig_cli_expect("other run refused" 1 "different run" train --method safedreamer --preset tiny --obs lidar
                 --steps 1200 --seed 2 --quiet --out ${cli_run})
  pig_cli_expect("same run without resume refused" 1 "--resume" train --method safedreamer --preset tiny --obs lidar
                 --steps 1200 --train-ratio 10 --eval-every 600 --eval-episodes 1 --log-every 200 --seed 1 --quiet
                 --out ${cli_run})
  pig_cli_expect("unknown Lagrangian exits 2" 2 "--lagrangian must be augmented or pid" train --lagrangian quadratic
                 --out ${cli_run}_x)
  pig_cli_expect("zero initial penalty exits 2" 2 "--penalty-init needs paper, safedreamer or a number in" train
                 --penalty-init 0 --out ${cli_run}_x)
  pig_cli_expect("pid gain with the augmented Lagrangian exits 2" 2 "belong to --lagrangian pid" train --pid-ki 0.2
                 --out ${cli_run}_x)
  pig_cli_expect("unknown cost estimator exits 2" 2 "--cost-estimator must be sum or mean" train
                 --cost-estimator max --out ${cli_run}_x)
  pig_cli_expect("unknown eval policy exits 2" 2 "--eval-policy must be sample or mode, got .greedy" train
                 --eval-policy greedy --out ${cli_run}_x)
  pig_cli_expect("unknown Lagrangian constant name exits 2" 2
                 "--lagrange-init needs paper, safedreamer or a number in .*, got .papers" train
                 --lagrange-init papers --out ${cli_run}_x)
  # (grep reads the help line by line: one line each.)
  pig_cli_expect("train --help says the cost limit bounds an estimate" 0 "keeps the estimate J_c <= d" train --help)
  pig_cli_expect("train --help gives the sum estimator's formula" 0 "sum   J_c = sum_\\(k<H\\) C_k, at a steady" train
                 --help)
  pig_cli_expect("train --help gives the mean estimator's formula" 0 "mean  J_c = mean_\\(k<H\\) C_k ~ c/\\(1-gamma\\)"
                 train --help)
  add_test(NAME "cli: train tiny lidar with the PID Lagrangian"
           COMMAND ${cli_pig} train --method safedreamer --preset tiny --obs lidar --steps 1200 --train-ratio 10
                   --eval-every 0 --log-every 200 --seed 1 --quiet --lagrangian pid --pid-ki 0.2 --pid-max 5
                   --cost-estimator mean --out ${CMAKE_CURRENT_BINARY_DIR}/data_cli/pid)
  set_tests_properties("cli: train tiny lidar with the PID Lagrangian" PROPERTIES FIXTURES_REQUIRED pig_cli_clean
                       FIXTURES_SETUP pig_cli_pid PASS_REGULAR_EXPRESSION "finished at 1200/1200")
  add_test(NAME "cli: eval of a PID run"
           COMMAND ${cli_pig} eval --run ${CMAKE_CURRENT_BINARY_DIR}/data_cli/pid --episodes 1 --seed 3)
  set_tests_properties("cli: eval of a PID run" PROPERTIES FIXTURES_REQUIRED pig_cli_pid
                       PASS_REGULAR_EXPRESSION "return .* \\+- ")
  pig_cli_expect("eval without run exits 1" 1 "no config.json" eval --run ${cli_run}_missing)
  pig_cli_expect("export without run exits 1" 1 "no config.json" export --run ${cli_run}_missing --out ${cli_run}_x.bin)
  pig_cli_expect("export without --out exits 2" 2 "--out" export --run ${cli_run})
  pig_cli_expect("plot --multiplier with a value exits 2" 2 "--multiplier takes no value" plot ${cli_run}
                 --multiplier=yes --out ${cli_run}_x.png)
  pig_cli_expect("plot without metrics exits 1" 1 "no metrics.jsonl" plot ${cli_run}_missing --out ${cli_run}_x.png)
  # A damaged config.json: eval reads the run's config back and names the key and its
  # text (std::stoll took "12abc" as 12, and stoull a negative seed as a huge one).
  # cmd is "eval --run" or "status": the command that reads the damaged config back.
  function(pig_cli_bad_config name tag cmd sed_expr regex)
    add_test(NAME "cli: ${name}"
             COMMAND sh -c "d=\"$1\"_bad_$2; rm -rf \"$d\"; mkdir -p \"$d\" && sed -E \"$3\" \"$1\"/config.json > \"$d\"/config.json && ! cmp -s \"$1\"/config.json \"$d\"/config.json || exit 3; out=$(\"$0\" $5 \"$d\" 2>&1); rc=$?; echo \"$out\"; test $rc -eq 1 && echo \"$out\" | grep -q -E -e \"$4\""
                     ${cli_pig} ${cli_run} ${tag} "${sed_expr}" "${regex}" "${cmd}")
    set_tests_properties("cli: ${name}" PROPERTIES FIXTURES_REQUIRED pig_cli_run)
  endfunction()
  pig_cli_bad_config("eval of a config.json whose steps has trailing text exits 1" steps "eval --run"
                     "s/(\"steps\": [0-9]+)/\\1abc/"
                     "config.json: .steps. should be an integer that fits its type, not '[0-9]+abc'")
  pig_cli_bad_config("eval of a config.json with a negative seed exits 1" seed "eval --run"
                     "s/\"seed\": [0-9]+/\"seed\": -1/"
                     "config.json: .seed. should be an integer >= 0 that fits its type, not '-1'")
  pig_cli_bad_config("status of a config.json whose steps has trailing text exits 1" status_steps status
                     "s/(\"steps\": [0-9]+)/\\1abc/"
                     "config.json: .steps. is missing or not a positive integer, not '[0-9]+abc'")
  # A number must be the whole flag value: strtoll and strtod alone skip leading blanks.
  # (--lagrangian is checked after the numbers: a binary that took " 12" stops there, with
  # another message.)
  pig_cli_expect("an integer flag with a leading blank exits 2" 2 "--steps needs an integer, got . 12." train
                 --steps " 12" --lagrangian quadratic --out ${cli_run}_x)
  pig_cli_expect("a number flag with a leading blank exits 2" 2 "--train-ratio needs a number in .*, got . 5." train
                 --train-ratio " 5" --lagrangian quadratic --out ${cli_run}_x)
  pig_cli_expect("plot --until 0 exits 2" 2 "--until needs a positive number" plot ${cli_run} --until 0
                 --out ${cli_run}_x.png)
  pig_cli_expect("plot --until with no number exits 2" 2 "--until needs a number, got .20k." plot ${cli_run}
                 --until 20k --out ${cli_run}_x.png)
endif()

# The Python tests (tests/python: pig report's statistics, tools/report.py), run by
# pytest with the system Python, which has the Debian numpy, matplotlib and scipy that
# tools/setup.sh --tests installs. Added only where `python3 -m pytest` runs at configure
# time; the sanitizer tree skips them, as its flags do not reach Python.
if(NOT PIG_SANITIZE)
  find_program(PIG_PYTEST_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(PIG_PYTEST_PYTHON NAMES python3)
  if(PIG_PYTEST_PYTHON)
    execute_process(COMMAND ${PIG_PYTEST_PYTHON} -m pytest --version RESULT_VARIABLE pig_pytest_rc OUTPUT_QUIET
                    ERROR_QUIET)
  endif()
  if(PIG_PYTEST_PYTHON AND pig_pytest_rc EQUAL 0)
    add_test(NAME "python: report" COMMAND ${PIG_PYTEST_PYTHON} -m pytest -q -p no:cacheprovider
                                           ${CMAKE_CURRENT_SOURCE_DIR}/python)
    # No cache or bytecode files in the source tree.
    set_tests_properties("python: report" PROPERTIES ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
  else()
    message(STATUS "python3 -m pytest not found: the test 'python: report' is not added (tools/setup.sh --tests)")
  endif()
endif()
