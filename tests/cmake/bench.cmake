# The up-front memory estimate (--max-memory's, estimateMemory in src/felt.cpp) against the peak RSS a run
# really has: felt_bench --size 256,512 runs the default pipeline on felt-sample photos of each size, each
# in a child process (its own VmHWM), and prints estimate / peak per size. Each must lie in [1.00, 1.15]:
# never below the peak (a limit would let a run through that then needs more), at most 15% above it.
# Memory, not time: concurrent tests do not move it.
#   ctest --test-dir build-<you> -L bench
if(TARGET felt_bench)
  set(BENCH_DIR ${CMAKE_CURRENT_BINARY_DIR}/bench)
  add_test(NAME bench_memory_estimate_within_15_percent
    COMMAND sh -c "rm -rf '${BENCH_DIR}' && mkdir -p '${BENCH_DIR}' || exit 1
      for n in 256 512; do \"$1\" photo '${BENCH_DIR}'/photo$n.png $n >/dev/null || exit 1; done
      \"$0\" --size 256,512 --input '${BENCH_DIR}/photo%d.png' --out '${BENCH_DIR}/out' > '${BENCH_DIR}/table.md' || exit 1
      cat '${BENCH_DIR}/table.md'
      rows=$(grep -E '^[|] (256|512) [|]' '${BENCH_DIR}/table.md')
      [ $(printf '%s\\n' \"$rows\" | grep -c .) -eq 2 ] || { echo 'no estimate / peak rows'; exit 1; }
      printf '%s\\n' \"$rows\" | awk -F'|' '{ r = $8 + 0; if (r < 1.0 || r > 1.15) { print \"size\" $2 \": estimate / peak \" r \" outside [1.00, 1.15]\"; bad = 1 } } END { exit bad }'"
      $<TARGET_FILE:felt_bench> $<TARGET_FILE:felt-sample>)
  set_tests_properties(bench_memory_estimate_within_15_percent PROPERTIES LABELS bench)
endif()
