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

# The same for models (issue 25): felt-sample spheres of 1 k, 100 k and 1 M triangles (.glb, through
# tinygltf), the 100 k one also as .obj (with its .mtl and PNG texture) and .ply (both through Assimp), and
# with --geometry ribbons and shells; each run felted at the default density (65,536 roots per layer), its
# estimate the run's own (made right after the read, before the surface is built) against its VmHWM.
if(TARGET felt_bench)
  add_test(NAME bench_model_memory_estimate_within_15_percent
    COMMAND sh -c "d='${BENCH_DIR}/models' && rm -rf \"$d\" && mkdir -p \"$d\" || exit 1
      for n in 32 316 1000; do \"$1\" sphere \"$d/sphere$n.glb\" $n || exit 1; done
      \"$1\" sphere \"$d/obj316.obj\" 316 && \"$1\" sphere \"$d/ply316.ply\" 316 || exit 1
      run() { name=$1; shift; \"$0\" --out \"$d/out\" \"$@\" > \"$d/$name.md\" || { echo \"$name failed\"; exit 1; }; cat \"$d/$name.md\"; }
      run glb --size 32,316,1000 --input \"$d/sphere%d.glb\"
      run obj --size 316 --input \"$d/obj%d.obj\"
      run ply --size 316 --input \"$d/ply%d.ply\"
      run ribbons --size 316 --input \"$d/sphere%d.glb\" -- --geometry ribbons
      run shells --size 316 --input \"$d/sphere%d.glb\" -- --geometry shells
      rows=$(cat \"$d\"/glb.md \"$d\"/obj.md \"$d\"/ply.md \"$d\"/ribbons.md \"$d\"/shells.md | grep -E '^[|] (32|316|1000) [|]')
      [ $(printf '%s\\n' \"$rows\" | grep -c .) -eq 7 ] || { echo 'not 7 estimate / peak rows'; exit 1; }
      printf '%s\\n' \"$rows\" | awk -F'|' '{ r = $8 + 0; if (r < 1.0 || r > 1.15) { print \"size\" $2 \": estimate / peak \" r \" outside [1.00, 1.15]\"; bad = 1 } } END { exit bad }'"
      $<TARGET_FILE:felt_bench> $<TARGET_FILE:felt-sample>)
  set_tests_properties(bench_model_memory_estimate_within_15_percent PROPERTIES LABELS bench TIMEOUT 1500)
endif()
