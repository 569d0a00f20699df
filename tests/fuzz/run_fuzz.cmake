# Runs the fuzzer for SECONDS with a scratch corpus in WORK seeded from SEEDS ('|'-separated).
string(REPLACE "|" ";" seed_dirs "${SEEDS}")
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}/corpus" "${WORK}/artifacts")
execute_process(
  COMMAND "${FUZZER}" -max_total_time=${SECONDS} -timeout=5 -rss_limit_mb=2048 -max_len=4096
          -print_final_stats=1 -artifact_prefix=${WORK}/artifacts/ "${WORK}/corpus" ${seed_dirs}
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "fuzz_scene failed (exit ${rc}); the crashing input is in ${WORK}/artifacts")
endif()
