# Sourced (not run) by viewer_samples/make-samples and scripts/make-readme-previews: sets $build to a felt
# build folder that holds felt and felt-sample: $FELT_BUILD, or else the first of $root/build,
# $root/build-*/ that has both (not build-sanitize/: its ASan felt is several times slower). Exits with
# an error naming the caller when there is none. Needs $root, the repository.
build=${FELT_BUILD:-}
if [ -z "$build" ]; then
  for d in "$root"/build "$root"/build-*; do
    case "$d" in */build-sanitize) continue ;; esac
    if [ -x "$d/felt" ] && [ -x "$d/felt-sample" ]; then build=$d; break; fi
  done
fi
if [ -z "$build" ] || [ ! -x "$build/felt" ] || [ ! -x "$build/felt-sample" ]; then
  echo "$(basename "$0"): error: no felt build found; build first (cmake -S . -B build && make -C build felt felt-sample) or set FELT_BUILD" >&2
  exit 1
fi
build=$(cd "$build" && pwd)
